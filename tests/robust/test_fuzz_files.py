"""The network spec, the vehicle file, estimator parameters and vehicle logs, fuzzed.

Each reader's result is a valid object or one line naming the file, the key
(for a log: the column) and the value; never another exception
(:func:`fuzzing.valid_or_named_error`).
"""

from __future__ import annotations

import base64
import re
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hypothesis import strategies as st

from estimators.registry import create, installed_kind_names, resolve
from fuzzing import (SCALARS, VALUES, apply, budgets, key_paths, mutations, run_property, toml_text,
                     valid_or_named_error)
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.logs.log_file import read_table
from runner.logs.vehicle_file import VEHICLE_KEYS, read_vehicle_file
from runner.logs.vehicle_log import read_vehicle_log
from sumo_net.spec import NetworkSpec

SPEC = tomllib.loads(resources.files("sumo_net").joinpath("specs/default.toml").read_text(encoding="utf-8"))
SPEC_SOURCE = "fuzzed_spec.toml"
#: Columns a vehicle log may have (runner.logs.vehicle_log's table) and one it ignores.
LOG_COLUMNS = ["time_s", "speed_mps", "accel_mps2", "engine_torque_nm", "gear_ratio", "traction_force_n",
               "yaw_rate_radps", "steer_angle_rad", "lat_accel_mps2", "gnss_speed_mps", "gnss_altitude_m", "brake",
               "shifting", "mass_ref_kg", "slope_ref_deg", "altitude_m", "comment"]
N_ROWS = 40


@pytest.mark.parametrize("budget", budgets())
def test_network_spec(budget):
    """Any change to the default spec's keys, nodes, roads, elements and routes."""
    paths = [*key_paths(SPEC), ("roads", 0, "elements"), ("routes", 0, "class"), ("nodes", 0, "heading_deg")]

    def check(changes):
        document = apply(SPEC, changes)
        spec = valid_or_named_error(lambda: NetworkSpec.from_dict(document, SPEC_SOURCE), SPEC_SOURCE, changes)
        if spec is not None:
            assert spec.routes and spec.roads

    run_property(budget, mutations(paths), check)


@pytest.mark.parametrize("budget", budgets())
def test_vehicle_file(budget, tmp_path):
    """The vehicle file written from fuzzed values of its keys (and unknown keys), read back."""
    path = tmp_path / "vehicle.toml"
    base = {key: default for key, (default, *_rest) in VEHICLE_KEYS.items() if default is not None}
    paths = [(key,) for key in VEHICLE_KEYS]

    def check(changes):
        path.write_text(toml_text(apply(base, changes)), encoding="utf-8")
        vehicle = valid_or_named_error(lambda: read_vehicle_file(path), str(path), changes)
        if vehicle is not None:
            assert np.isfinite(vehicle.vehicle_params(10_000.0)["final_drive"])

    run_property(budget, mutations(paths), check)


def _params_changes(kind: str) -> st.SearchStrategy:
    names = list(resolve(kind).hyperparameters())
    key = st.one_of(st.sampled_from(names), st.text(min_size=1, max_size=8))
    return st.dictionaries(key, VALUES, min_size=1, max_size=3)


@pytest.mark.parametrize("budget", budgets())
def test_estimator_parameters(budget):
    """Every built-in kind with fuzzed hyperparameters: an estimator, or one line naming the kind, name and value."""
    kinds = installed_kind_names()
    assert len(kinds) >= 5
    strategy = st.sampled_from(kinds).flatmap(lambda kind: st.tuples(st.just(kind), _params_changes(kind)))

    def check(example):
        kind, params = example
        changes = [((name,), value) for name, value in params.items()]
        names = (repr(kind), resolve(kind).cls.__name__)  # the registry names the kind, the class its own name
        estimator = valid_or_named_error(lambda: create(kind, **params), names, changes)
        if estimator is not None:
            assert estimator.get_params()

    run_property(budget, strategy, check)


#: Values out of the range of most hyperparameters (probabilities, forgetting factors, positive numbers), and
#: extremes whose squares or ratios overflow or underflow a float.
OUT_OF_RANGE = (0.0, -1.0, 2.0, 1e300, 1e-300)


def test_an_out_of_range_hyperparameter_is_named_by_the_key_given():
    """Every kind's every hyperparameter at each of :data:`OUT_OF_RANGE`: a refusal names that key and value."""
    refused = 0
    for kind in installed_kind_names():
        for name in resolve(kind).hyperparameters():
            for value in OUT_OF_RANGE:
                try:
                    create(kind, **{name: value})
                except ValueError as err:
                    refused += 1
                    assert re.search(rf"\b{name} ?= ?{re.escape(repr(value))}", str(err)), (kind, name, str(err))
    assert refused >= 100


def _valid_log() -> pd.DataFrame:
    times = np.round(np.arange(N_ROWS) * 0.1, 6)
    return pd.DataFrame({"time_s": times, "speed_mps": 10.0 + 0.2 * times, "accel_mps2": 0.2,
                         "traction_force_n": 4000.0, "brake": 0, "mass_ref_kg": 9000.0})


#: A log cell as a user's file may hold it: any text, a number, or an empty cell.
CELLS = st.one_of(SCALARS.map(str), st.text(max_size=12), st.just(""))
#: A whole parquet column of one type.
COLUMNS = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=N_ROWS, max_size=N_ROWS),
    st.lists(st.integers(-(2**63), 2**63 - 1), min_size=N_ROWS, max_size=N_ROWS),
    st.lists(st.booleans(), min_size=N_ROWS, max_size=N_ROWS),
    st.lists(st.text(max_size=6), min_size=N_ROWS, max_size=N_ROWS),
    st.lists(st.datetimes(), min_size=N_ROWS, max_size=N_ROWS),
)


@pytest.fixture
def vehicle(tmp_path):
    path = tmp_path / "vehicle.toml"
    path.write_text("")
    return read_vehicle_file(path)


def _check_log(path: Path, vehicle, columns: list[str]) -> None:
    """``read_vehicle_log`` gives a log, or one line naming the file and (when given) one of ``columns``."""
    try:
        log = read_vehicle_log(path, vehicle)
    except ValueError as err:
        message = str(err)
        assert "\n" not in message.strip() and str(path) in message, message
        assert not columns or any(repr(c) in message or c in message for c in columns), (columns, message)
        return
    assert len(log.time_s) >= 1 and np.all(np.diff(log.time_s) > 0)


@pytest.mark.parametrize("budget", budgets())
def test_csv_log_cells(budget, vehicle, tmp_path):
    """A valid CSV log with one to three cells (of known or unknown columns) replaced by arbitrary text."""
    path = tmp_path / "log.csv"
    change = st.tuples(st.sampled_from(LOG_COLUMNS), st.integers(0, N_ROWS - 1), CELLS)

    def check(changes):
        table = _valid_log().astype(object)
        for column, row, cell in changes:
            if column not in table:
                table[column] = ""
            table.loc[row, column] = cell
        path.write_text(table.to_csv(index=False), encoding="utf-8")
        _check_log(path, vehicle, [])

    run_property(budget, st.lists(change, min_size=1, max_size=3), check)


@pytest.mark.parametrize("budget", budgets())
def test_parquet_log_columns(budget, vehicle, tmp_path):
    """A valid parquet log with one or two columns replaced by a column of arbitrary values of one type."""
    path = tmp_path / "log.parquet"
    change = st.tuples(st.sampled_from(LOG_COLUMNS), COLUMNS)

    def check(changes):
        table = _valid_log()
        for column, values in changes:
            table[column] = values
        table.to_parquet(path, index=False)
        _check_log(path, vehicle, [column for column, _ in changes])

    run_property(budget, st.lists(change, min_size=1, max_size=2), check)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("budget", budgets())
def test_log_bytes(budget, suffix, vehicle, tmp_path):
    """Arbitrary bytes, a valid log cut short or spliced with bytes: a log or one line naming the file."""
    path = tmp_path / f"log{suffix}"
    if suffix == ".csv":
        valid = _valid_log().to_csv(index=False).encode()
    else:
        _valid_log().to_parquet(path, index=False)
        valid = path.read_bytes()
    spliced = st.tuples(st.integers(0, len(valid)), st.integers(0, 64), st.binary(max_size=16)).map(
        lambda c: valid[:c[0]] + c[2] + valid[c[0] + c[1]:])
    data = st.one_of(st.binary(max_size=300), spliced, st.integers(0, len(valid)).map(lambda n: valid[:n]))

    def check(content: bytes):
        path.write_bytes(content)
        _check_log(path, vehicle, [])
        try:
            read_table(path)
        except ValueError as err:
            assert "\n" not in str(err).strip() and str(path) in str(err)

    run_property(budget, data, check)


def _damage_pandas_metadata(path: Path, old: bytes, new: bytes) -> None:
    """Replace the bytes ``old`` by ``new`` (as long) in the pandas metadata the parquet file at ``path`` holds.

    pyarrow reads the pandas metadata from the Arrow schema stored in base64 under the schema metadata key
    ``ARROW:schema`` (every file pandas writes has it; the plain ``pandas`` key is then not read): the bytes
    changed are those of that stored schema.
    """
    data = path.read_bytes()
    encoded = pq.ParquetFile(path).metadata.metadata[b"ARROW:schema"]
    schema = base64.b64decode(encoded)
    assert len(new) == len(old) and schema.count(old) == 1 and data.count(encoded) == 1
    path.write_bytes(data.replace(encoded, base64.b64encode(schema.replace(old, new))))


@pytest.mark.parametrize(("old", "new", "says"), [
    (b'{"index_columns"', b'!"index_columns"', "is not JSON (Expecting value at character 0)"),
    (b'"index_columns"', b'"\xffndex_columns"', "is not UTF-8 text (byte 2: 0xff)"),
    (b'"index_columns"', b'"index_columnz"', "does not describe its columns (KeyError: 'index_columns')"),
    (b'"time_s", "pandas_type": "float64", "numpy_type": "float64"',
     b'"time_s", "pandas_type": "float64", "numpy_type": "flzat64"', "does not describe its columns (TypeError: "),
], ids=["JSONDecodeError", "UnicodeDecodeError", "KeyError", "TypeError"])
def test_a_parquet_log_with_damaged_pandas_metadata_is_bad_input(old, new, says, capsys, tmp_path):
    """Bytes of a real parquet log's pandas metadata changed: one line naming the file and the damage, exit 2."""
    path = tmp_path / "log.parquet"
    _valid_log().to_parquet(path, index=False)
    assert len(read_table(path)) == N_ROWS
    _damage_pandas_metadata(path, old, new)
    (tmp_path / "vehicle.toml").write_text("")
    code = main(["estimate", str(path), "--vehicle", str(tmp_path / "vehicle.toml"), "--out", str(tmp_path / "e")])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT and err.count("\n") == 1 and "Traceback" not in err, err
    assert f"{path}: a damaged parquet log: its pandas metadata" in err and says in err, err
