"""Faults of the machine: a disk that fills up mid-run, truncated and corrupted run-directory files.

A full disk is an ``OSError(ENOSPC)`` raised inside the one writer
(:func:`sumo_net.files.write_atomically`) once the run has written a few
chunks, in a real ``massgrade run`` process.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from analysis.rundir import MANIFEST_FILE, STEPS_DIR, SUMMARY_FILE, read_manifest
from runner.sim.checkpoints import latest_checkpoint, load_checkpoint

pytestmark = pytest.mark.sumo

EXPERIMENT = """
name = "faults"
seed = 3
[run]
duration_s = 60.0
rows_per_chunk = 400
checkpoint_every_s = 0.0
[fleet]
n_trucks = 4
[[estimators]]
name = "mffrls"
kind = "mffrls"
[[estimators]]
name = "imm_ckf"
kind = "imm_ckf"
"""
#: ``massgrade run`` whose writer fails with ENOSPC on every chunk after the first FULL_AFTER.
FULL_DISK_RUN = """
import errno, os, sys
import sumo_net.files as files
from runner.cli.main import main

real, chunks = files.write_atomically, []

def write_atomically(path, write):
    if path.parent.name == sys.argv[1]:
        chunks.append(path)
        if len(chunks) > int(sys.argv[2]):
            def full(tmp):
                tmp.write_bytes(b"PAR1 half a chunk")
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real(path, full)
    return real(path, write)

files.write_atomically = write_atomically
sys.exit(main(sys.argv[3:]))
"""
FULL_AFTER = 2


def _massgrade(*args: str, full_after: int | None = None) -> subprocess.CompletedProcess:
    prefix = ["-c", FULL_DISK_RUN, STEPS_DIR, str(full_after)] if full_after is not None else ["-m", "runner.cli.main"]
    return subprocess.run([sys.executable, *prefix, *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def experiment(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("faults") / "faults.toml"
    path.write_text(EXPERIMENT)
    return path


@pytest.fixture(scope="module")
def uninterrupted(experiment) -> Path:
    out = experiment.parent / "whole"
    done = _massgrade("run", str(experiment), "--out", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    assert len(read_manifest(out)["chunks"]) > FULL_AFTER + 1
    return out


def test_a_full_disk_names_the_chunk_keeps_what_was_written_and_resume_finishes(experiment, uninterrupted, tmp_path):
    out = tmp_path / "run"
    stopped = _massgrade("run", str(experiment), "--out", str(out), "--quiet", full_after=FULL_AFTER)
    assert stopped.returncode == 1
    chunk = out / STEPS_DIR / f"{read_manifest(uninterrupted)['chunks'][FULL_AFTER]}"
    assert stopped.stderr == f"massgrade: error: {chunk}: No space left on device\n"
    manifest = read_manifest(out)
    assert manifest["status"] != "complete" and len(manifest["chunks"]) == FULL_AFTER
    for name in manifest["chunks"]:  # every chunk written before the fault reads
        assert len(pd.read_parquet(out / STEPS_DIR / name)) > 0
    assert not chunk.exists() and not list(out.rglob(".*.tmp-*"))  # no half chunk left behind
    _state, loop_file = latest_checkpoint(out)
    step_index, _loop = load_checkpoint(loop_file)
    assert step_index > 0

    resumed = _massgrade("run", str(experiment), "--out", str(out), "--quiet", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / SUMMARY_FILE).read_bytes() == (uninterrupted / SUMMARY_FILE).read_bytes()
    for name in read_manifest(uninterrupted)["chunks"]:
        assert (out / STEPS_DIR / name).read_bytes() == (uninterrupted / STEPS_DIR / name).read_bytes()
    assert (out / MANIFEST_FILE).is_file()
