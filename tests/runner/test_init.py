"""``massgrade init``: the built-in default experiment as a commented file, true to the code."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path

import pytest

from runner.cli.main import main
from runner.cli.init import INIT_FILE, write_default_experiment
from runner.experiment.configs import RunConfig, ScoringConfig
from runner.experiment.schema import load_experiment, parse_experiment
from runner.experiment.grid import expand_grid
from runner.truck.driver import DriverExcitation
from runner.truck.sensor_config import SensorConfig
from sumo_net.fleet_spec import FLEET_KEYS

#: A commented-out key showing its default: "# key = value" (examples read "# e.g. key = ...").
_DEFAULT_LINE = re.compile(r"^# (\w+ = .*)$")


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> Path:
    return write_default_experiment(tmp_path_factory.mktemp("init"))


def _sections(text: str) -> dict[str, str]:
    """Text of each table, from its header to the next (commented ``# [grid]`` counts as a header)."""
    parts = re.split(r"^(#? ?\[\[?\w+\]?\])$", text, flags=re.M)
    return {header.strip("# []"): body for header, body in zip(parts[1::2], parts[2::2])}


def test_init_writes_a_file_that_loads_as_the_built_in_default(written):
    assert written.name == INIT_FILE
    mine, builtin = load_experiment(written), load_experiment(None)
    assert mine.document == builtin.document
    assert mine.run_id == builtin.run_id and mine.config_hash == builtin.config_hash


def test_every_key_of_every_table_is_in_the_file_with_a_comment(written):
    sections = _sections(written.read_text())
    expected = {
        "run": {f.name for f in dataclasses.fields(RunConfig)},
        "scoring": {f.name for f in dataclasses.fields(ScoringConfig)},
        "sensors": {f.name for f in dataclasses.fields(SensorConfig)} | {"preset"},
        "driver": {f.name for f in dataclasses.fields(DriverExcitation)},
        "fleet": set(FLEET_KEYS),  # FleetSpec's fields parsed from them (classes -> class_shares, ...)
        "network": {"spec", "net", "routes"},
    }
    for table, keys in expected.items():
        lines = [line for line in sections[table].splitlines() if re.match(r"^(# (e\.g\. )?)?\w+ = ", line)]
        found = {re.sub(r"^(# (e\.g\. )?)?", "", line).split(" = ")[0] for line in lines}
        assert found == keys, table
        assert all("  # " in line for line in lines), f"[{table}]: a key without its comment"


def test_uncommenting_every_default_changes_nothing(written):
    text = written.read_text()
    head, grid = text.split("# [grid]")
    uncommented = "\n".join(_DEFAULT_LINE.sub(r"\1", line) for line in head.splitlines())
    assert uncommented != head.rstrip("\n")
    doc = tomllib.loads(uncommented)
    assert set(doc["sensors"]) == {f.name for f in dataclasses.fields(SensorConfig)} | {"preset"}
    assert set(doc["driver"]) == {f.name for f in dataclasses.fields(DriverExcitation)}
    assert doc["estimators"][0]["params"] == {} and doc["faults"][0]["duration_s"] == 0.0
    experiment = parse_experiment(doc, str(written), written.parent)
    assert experiment.config_hash == load_experiment(None).config_hash
    assert experiment.run == RunConfig(duration_s=1200.0) and experiment.sensors == SensorConfig()


def test_the_commented_grid_example_expands_to_valid_experiments(written):
    text = written.read_text()
    grid = "[grid]" + "\n".join(line.removeprefix("# ") for line in text.split("# [grid]")[1].splitlines())
    doc = {**tomllib.loads(text), **tomllib.loads(grid)}
    points = expand_grid(doc, str(written), written.parent)
    assert len(points) == 3 * 2 * 2 * 2
    assert {p.seed for p in points} == {1, 2, 3}


def test_init_refuses_to_overwrite_unless_forced(tmp_path, capsys):
    assert main(["init", str(tmp_path)]) == 0
    assert f"wrote {tmp_path / INIT_FILE}" in capsys.readouterr().out
    (tmp_path / INIT_FILE).write_text("# mine\n")
    assert main(["init", str(tmp_path)]) == 2
    assert f"{tmp_path / INIT_FILE}: exists; pass --force" in capsys.readouterr().err
    assert (tmp_path / INIT_FILE).read_text() == "# mine\n"
    assert main(["init", str(tmp_path), "--force"]) == 0
    assert load_experiment(tmp_path / INIT_FILE).run_id == load_experiment(None).run_id


def test_init_writes_into_the_current_directory_by_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["init"]) == 0
    assert (tmp_path / INIT_FILE).is_file()
