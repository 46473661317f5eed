"""A real run's directory has only the names analysis.rundir gives; older versions are read, newer refused.

One tiny run through libsumo (two trucks, 40 s, a chunk every 100 steps,
a checkpoint after every chunk, its report) and a replay of it into its
default directory are made once for the module.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from analysis.metrics.summary import summarize_run
from analysis.rundir import (
    CHECKPOINT_DIR, EXPERIMENT_FILE, MANIFEST_FILE, REPLAY_PREFIX, RUN_FILE, SCENARIO_DIR, SCHEMA_VERSION, STEPS_DIR,
    SUMMARY_FILE, TRUCKS_FILE, VERSION_KEY, checkpoint_names, chunk_name, chunk_paths, estimate_column,
    fault_column, load_summary, parse_column, read_experiment, read_manifest, read_run_record, replay_dir_name,
    sensor_column, step_columns, true_column, write_experiment, write_manifest, write_run_record,
)
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.execute.replay import replay_run, variants_key
from runner.execute.run import run_experiment
from runner.experiment.schema import parse_experiment

RUN_FILES = {EXPERIMENT_FILE, RUN_FILE, MANIFEST_FILE, TRUCKS_FILE, SUMMARY_FILE, STEPS_DIR, SCENARIO_DIR}
DOC = {"name": "layout", "seed": 6, "faults": "paper", "fleet": {"n_trucks": 2},
       "run": {"duration_s": 40.0, "rows_per_chunk": 200, "checkpoint_every_s": 0.0},
       "scoring": {"warmup_s": 10.0, "converged_window_s": 10.0}}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """(experiment, run result, replay outcome) of the module's run."""
    experiment = parse_experiment(DOC, "layout.toml", Path.cwd())
    result = run_experiment(experiment, tmp_path_factory.mktemp("layout") / "run", progress=False)
    return experiment, result, replay_run(result.run_dir)


def _check_run_dir(run_dir: Path, extra: set[str]) -> None:
    """Every entry of ``run_dir`` is one of the layout's (or in ``extra``); the steps are the manifest's chunks."""
    assert {p.name for p in run_dir.iterdir()} - extra == RUN_FILES
    chunks = read_manifest(run_dir)["chunks"]
    assert len(chunks) >= 3 and chunks == [chunk_name(k) for k in range(len(chunks))]
    assert sorted(p.name for p in (run_dir / STEPS_DIR).iterdir()) == chunks  # no temp file, no stray chunk
    for name in (EXPERIMENT_FILE, RUN_FILE, MANIFEST_FILE):
        assert json.loads((run_dir / name).read_text())[VERSION_KEY] == SCHEMA_VERSION == 2, name


@pytest.mark.sumo
def test_every_file_and_folder_of_a_run_and_its_replay_has_the_layouts_name(run):
    experiment, result, replay = run
    run_dir = result.run_dir
    report = {path.relative_to(run_dir).parts[0] for path in result.report}
    assert {"report.md", "report.html"} <= report
    replay_name = replay_dir_name(variants_key(experiment.estimators))
    assert replay.out_dir == run_dir / replay_name
    _check_run_dir(run_dir, report | {CHECKPOINT_DIR, replay_name})
    _check_run_dir(replay.out_dir, set())
    saved = {p.name for p in (run_dir / CHECKPOINT_DIR).iterdir()}
    last = len(read_manifest(run_dir)["chunks"]) - 1
    assert saved and saved <= {name for k in range(last + 1) for name in checkpoint_names(k)}


@pytest.mark.sumo
def test_every_recorded_column_is_a_key_position_truth_sensor_fault_or_estimate(run):
    experiment, result, _replay = run
    columns = step_columns(result.run_dir)
    kinds = {column: parse_column(column) for column in columns}
    assert "other" not in {parsed.kind for parsed in kinds.values()}
    rebuilt = {"true": true_column, "sensor": sensor_column, "fault": fault_column}
    for column, parsed in kinds.items():
        if parsed.kind in rebuilt:
            assert rebuilt[parsed.kind](parsed.name) == column
        elif parsed.kind == "estimate":
            assert estimate_column(parsed.variant, parsed.name) == column
    assert {p.variant for p in kinds.values() if p.kind == "estimate"} == {v.name for v in experiment.estimators}
    assert {p.name for p in kinds.values() if p.kind == "fault"} == {f.label for f in experiment.faults}


def _with_version(source: Path, target: Path, version: int) -> Path:
    """A copy of a run directory whose records say ``version`` (1: no version, as massgrade wrote before)."""
    shutil.copytree(source, target, ignore=shutil.ignore_patterns(CHECKPOINT_DIR, f"{REPLAY_PREFIX}*"))
    manifest = read_manifest(source)
    write_manifest(target, manifest["status"], manifest["chunks"], manifest["rows"], manifest["last_t_s"],
                   manifest["record_every"], manifest["step_s"], schema_version=version)
    write_run_record(target, read_run_record(source), schema_version=version)
    write_experiment(target, read_experiment(source), schema_version=version)
    return target


@pytest.mark.sumo
def test_a_version_1_run_directory_is_read_scored_and_replayed(run, tmp_path, capsys):
    _experiment, result, _replay = run
    old = _with_version(result.run_dir, tmp_path / "v1", 1)
    assert all(VERSION_KEY not in json.loads((old / name).read_text())
               for name in (EXPERIMENT_FILE, RUN_FILE, MANIFEST_FILE))
    assert read_manifest(old)[VERSION_KEY] == SCHEMA_VERSION  # migrated on read
    assert [p.name for p in chunk_paths(old)] == read_manifest(result.run_dir)["chunks"]
    pd.testing.assert_frame_equal(summarize_run(old), load_summary(result.run_dir))
    assert main(["summary", str(old)]) == 0 and "mffrls" in capsys.readouterr().out
    replayed = replay_run(old, out_dir=tmp_path / "replayed")
    assert replayed.differing == [] and replayed.checked
    assert json.loads((replayed.out_dir / RUN_FILE).read_text())[VERSION_KEY] == SCHEMA_VERSION


@pytest.mark.sumo
def test_a_newer_run_directory_is_refused_with_one_line_and_exit_2(run, tmp_path, capsys):
    _experiment, result, _replay = run
    new = _with_version(result.run_dir, tmp_path / "v3", 3)
    for command in (["summary", str(new)], ["scores", str(new)], ["replay", str(new), "--out", str(tmp_path / "r")]):
        assert main(command) == EXIT_BAD_INPUT, command
        error = capsys.readouterr().err
        assert error.count("\n") == 1 and error.startswith(f"massgrade: error: {new}/"), command
        assert error.endswith(": run-directory schema version 3; this massgrade reads versions 1-2\n"), command
    assert not (tmp_path / "r").exists()
