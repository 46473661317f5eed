"""The experiment file, its tables and its grid, fuzzed: a valid experiment or one line naming file, key and value."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest
from hypothesis import strategies as st

from estimators.bank import VARIANT_KEYS
from estimators.registry import resolve
from fuzzing import VALUES, apply, budgets, key_paths, mutations, run_property, toml_text, valid_or_named_error
from runner.experiment.configs import RunConfig, ScoringConfig
from runner.experiment.grid import expand_grid, run_name
from runner.experiment.schema import TOP_KEYS, load_experiment, parse_experiment, read_experiment_document
from runner.truck.driver import DriverExcitation
from runner.truck.faults import FaultSpec
from runner.truck.sensor_config import SensorConfig
from sumo_net.fleet_spec import FLEET_KEYS

BASE, _, _ = read_experiment_document(None)
SOURCE = "fuzzed.toml"
#: A small experiment for the grid (each grid point is parsed: keep them cheap).
SMALL = {"name": "g", "run": {"duration_s": 60.0}, "fleet": {"n_trucks": 2},
         "faults": [{"name": "f", "kind": "burst", "signal": "accel_long_mps2", "times_s": [5.0], "sigma": 0.5}],
         "estimators": [{"name": "m", "kind": "mffrls"}, {"name": "s", "kind": "imm_ckf", "preset": "tuned",
                                                                    "mass_source": "m"}]}


def experiment_paths(document: dict) -> list[tuple]:
    """Every key of ``document`` and every key the experiment file knows, in its tables and arrays of tables."""
    paths = key_paths(document) + [(key,) for key in TOP_KEYS]
    paths += [("run", f.name) for f in fields(RunConfig)] + [("scoring", f.name) for f in fields(ScoringConfig)]
    paths += [("fleet", key) for key in FLEET_KEYS]
    paths += [("fleet", "classes", "rigid_6t"), ("fleet", "load", "kg"), ("fleet", "load", "fraction"),
              ("fleet", "routes", "highway"), ("fleet", "driver", "accel_mps2"), ("fleet", "driver", "decel_mps2")]
    paths += [("driver", f.name) for f in fields(DriverExcitation)]
    paths += [("sensors", "preset")] + [("sensors", f.name) for f in fields(SensorConfig)]
    paths += [("network", "spec"), ("network", "net"), ("network", "routes"), ("network", "routes", "north")]
    for i, _fault in enumerate(document.get("faults", [])):
        paths += [("faults", i, f.name) for f in fields(FaultSpec)]
    for i, table in enumerate(document.get("estimators", [])):
        paths += [("estimators", i, key) for key in VARIANT_KEYS]
        paths += [("estimators", i, "params", name) for name in resolve(table["kind"]).hyperparameters()]
    return sorted(set(paths), key=repr)


PATHS = experiment_paths(BASE)


def _check_experiment(changes, base: Path) -> None:
    document = apply(BASE, changes)
    experiment = valid_or_named_error(lambda: parse_experiment(document, SOURCE, base), SOURCE, changes,
                                      document=document)
    if experiment is not None:  # what `massgrade run` computes right after reading it
        assert experiment.run.n_steps >= 1
        assert experiment.run_id and experiment.config_hash


@pytest.mark.parametrize("budget", budgets())
def test_experiment_document(budget, tmp_path):
    run_property(budget, mutations(PATHS), lambda changes: _check_experiment(changes, tmp_path))


def test_a_table_made_by_one_key_is_named_with_the_key_it_lacks(tmp_path):
    changes = [(("fleet", "driver", "accel_mps2"), 3.0)]
    document = apply(BASE, changes)
    with pytest.raises(AssertionError, match="names no changed key"):  # without the document: only the value counts
        _check_named(document, changes, tmp_path, None)
    _check_named(document, changes, tmp_path, document)
    wrong = apply(document, [(("fleet", "driver", "decel_mps2"), 1.0)])  # not missing there: the message is wrong
    with pytest.raises(AssertionError, match="names no changed key"):
        _check_named(document, changes, tmp_path, wrong)


def _check_named(document: dict, changes: list, base: Path, given: dict | None) -> None:
    valid_or_named_error(lambda: parse_experiment(document, SOURCE, base), SOURCE, changes, document=given)


def test_the_issue_cases_name_file_key_and_value(tmp_path):
    for value in (float("inf"), float("nan"), 1e308):
        changes = [(("run", "duration_s"), value)]
        with pytest.raises(ValueError, match=r"fuzzed.toml: \[run\] duration_s = (inf|nan|1e\+308)"):
            parse_experiment(apply(BASE, changes), SOURCE, tmp_path)


@pytest.mark.parametrize("key", ["forgetting_mass", "forgetting_grade"])
def test_an_rls_mf_forgetting_factor_is_named_by_its_key(key, tmp_path):
    """rls_mf's forgetting factors out of range in [[estimators]] params: the message names the key and value."""
    index = next(i for i, table in enumerate(BASE["estimators"]) if table["kind"] == "rls_mf")
    changes = [(("estimators", index, "params", key), 0.0)]
    with pytest.raises(ValueError, match=rf"fuzzed.toml: .*'rls_mf'.*\b{key}=0\.0 is invalid"):
        parse_experiment(apply(BASE, changes), SOURCE, tmp_path)


@pytest.mark.parametrize("changes, named", [
    ([(("network", "spec"), "default"), (("network", "net"), 0.0)], "net = 0.0"),  # net checked before spec
    ([(("estimators", 0, "params", "kind"), 0.0)], "{'kind': 0.0}"),               # named like create's kind
], ids=["net-beside-spec", "params-kind"])
def test_the_long_budget_findings_name_the_key_given(changes, named, tmp_path):
    document = apply(BASE, changes)
    with pytest.raises(ValueError) as err:
        parse_experiment(document, SOURCE, tmp_path)
    message = str(err.value)
    assert "\n" not in message and named in message, message
    _check_named(document, changes, tmp_path, document)  # and the property of the long budget holds


@pytest.mark.parametrize("budget", budgets())
def test_experiment_file_bytes(budget, tmp_path):
    """Arbitrary bytes, the default file cut or spliced with bytes, a key given twice: one line naming the file."""
    text = (Path(__file__).parents[2] / "runner/experiment/builtin/default.toml").read_bytes()
    spliced = st.tuples(st.integers(0, len(text)), st.integers(0, 64), st.binary(max_size=16)).map(
        lambda c: text[:c[0]] + c[2] + text[c[0] + c[1]:])
    doubled = st.sampled_from(text.splitlines(keepends=True)).map(lambda line: text + b"\n[run]\n" + line)
    data = st.one_of(st.binary(max_size=200), spliced, doubled, st.just(b""), st.just(text[: len(text) // 2]))
    path = tmp_path / "experiment.toml"
    run_property(budget, data, lambda example: _check_file(example, path))


def _check_file(data: bytes, path: Path) -> None:
    path.write_bytes(data)
    try:
        load_experiment(path)
    except ValueError as err:
        message = str(err)
        assert "\n" not in message.strip() and str(path) in message, message


@pytest.mark.parametrize("budget", budgets())
def test_experiment_file_written_from_fuzzed_values(budget, tmp_path):
    """The fuzzed document written as TOML and read back: the same property as for the parsed document."""
    path = tmp_path / "experiment.toml"
    small_paths = experiment_paths(SMALL)

    def check(changes):
        document = apply(SMALL, changes)
        path.write_text(toml_text(document), encoding="utf-8")
        valid_or_named_error(lambda: load_experiment(path), str(path), changes, document=document)

    run_property(budget, mutations(small_paths), check)


def _grid(draw_axes) -> dict:
    return {**SMALL, "grid": draw_axes}


GRID_KEYS = st.one_of(st.sampled_from([".".join(map(str, p)) for p in experiment_paths(SMALL)
                                       if not any(isinstance(part, int) for part in p)]),
                      st.sampled_from(["estimators.m.params.forgetting", "estimators.s.params.gate",
                                       "faults.f.sigma", "faults.g.sigma", "estimators.m"]),
                      st.text(max_size=12))
GRID_AXES = st.dictionaries(GRID_KEYS, st.one_of(st.lists(VALUES, max_size=3), VALUES), min_size=1, max_size=2)


def _check_grid(axes: dict, base: Path) -> None:
    changes = [((key, *key.split(".")), value) for key, value in axes.items()]
    changes += [((key,), key) for key in axes]  # an axis whose key is wrong is named by its key alone
    experiments = valid_or_named_error(lambda: expand_grid(_grid(axes), SOURCE, base), SOURCE, changes)
    for experiment in experiments or []:
        assert run_name(experiment) and experiment.config_hash


@pytest.mark.parametrize("budget", budgets())
def test_experiment_grid(budget, tmp_path):
    run_property(budget, GRID_AXES, lambda axes: _check_grid(axes, tmp_path))
