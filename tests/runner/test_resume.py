"""A stopped run continues from its checkpoint and ends exactly as an uninterrupted run."""

import pickle
import signal
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from analysis.rundir import CHUNK_GLOB, EXPERIMENT_FILE, STEPS_DIR, SUMMARY_FILE, read_manifest
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.sim.checkpoints import CHECKPOINT_VERSION, HEADER, checkpoint_version, latest_checkpoint, load_checkpoint
from small_runs import experiment_toml, start_massgrade, wait_for_chunks

#: The resumed experiment's settings (:func:`small_runs.experiment_toml`).
SETTINGS = {"name": "resume", "seed": 4, "faults": "paper", "estimators": ("mffrls", "imm_ckf"),
            "run": {"duration_s": 100.0, "rows_per_chunk": 500, "checkpoint_every_s": 0.0}, "fleet": {"n_trucks": 5}}
EXPERIMENT = experiment_toml(**SETTINGS)


def _run(*args: str) -> subprocess.Popen:
    return start_massgrade("run", *args, "--quiet")


def _stop_after_chunks(run_dir: Path, process: subprocess.Popen, chunks: int, sig: int) -> None:
    wait_for_chunks(run_dir, chunks)
    process.send_signal(sig)
    process.wait(timeout=60)


def _steps(run_dir: Path) -> pd.DataFrame:
    steps = pd.concat(pd.read_parquet(p) for p in sorted((run_dir / STEPS_DIR).glob(CHUNK_GLOB)))
    return steps.sort_values(["t_s", "truck_id"]).reset_index(drop=True).astype({"truck_id": str, "edge": str})


@pytest.mark.sumo
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_resumed_run_equals_the_uninterrupted_one(experiment_file, uninterrupted_run, tmp_path, sig):
    out = tmp_path / "stopped"
    process = _run(str(experiment_file), "--out", str(out))
    _stop_after_chunks(out, process, 2, sig)
    assert process.returncode == (130 if sig == signal.SIGTERM else -signal.SIGKILL)
    assert read_manifest(out)["status"] != "complete"
    assert latest_checkpoint(out) is not None
    resumed = _run(str(experiment_file), "--out", str(out), "--resume")
    assert resumed.wait(timeout=120) == 0, resumed.stderr.read()
    assert (out / SUMMARY_FILE).read_bytes() == (uninterrupted_run / SUMMARY_FILE).read_bytes()
    pd.testing.assert_frame_equal(_steps(out), _steps(uninterrupted_run))


@pytest.mark.sumo
def test_resume_refuses_another_experiment_and_a_run_without_checkpoint(experiment_file, uninterrupted_run, tmp_path,
                                                                        capsys):
    other = tmp_path / "other.toml"
    other.write_text(experiment_toml(**{**SETTINGS, "seed": 5}))
    assert main(["run", str(other), "--out", str(uninterrupted_run), "--resume", "--quiet"]) == EXIT_BAD_INPUT
    assert "cannot resume" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["run", str(experiment_file), "--out", str(empty), "--resume", "--quiet"]) == EXIT_BAD_INPUT
    assert EXPERIMENT_FILE in capsys.readouterr().err


@pytest.mark.sumo
def test_resume_refuses_a_checkpoint_of_another_version_in_one_line(experiment_file, tmp_path, capsys):
    out = tmp_path / "stopped"
    _stop_after_chunks(out, _run(str(experiment_file), "--out", str(out)), 2, signal.SIGTERM)
    _state, loop_file = latest_checkpoint(out)
    assert checkpoint_version(loop_file) == CHECKPOINT_VERSION == 5
    step_index, loop = load_checkpoint(loop_file)
    assert step_index >= 0 and loop.recorder.chunk_names
    unversioned = pickle.dumps((step_index, loop))  # what massgrade wrote before checkpoints carried a version
    older, newer = HEADER + b"4\n" + unversioned, HEADER + b"6\n" + unversioned
    for data, version in ((unversioned, 1), (older, 4), (newer, 6)):
        loop_file.write_bytes(data)
        assert checkpoint_version(loop_file) == version
        assert main(["run", str(experiment_file), "--out", str(out), "--resume", "--quiet"]) == EXIT_BAD_INPUT
        error = capsys.readouterr().err
        assert error == (f"massgrade: error: {loop_file}: checkpoint version {version}; this massgrade reads "
                         "version 5 (run the experiment again without --resume)\n")
