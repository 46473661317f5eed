"""Faults of the machine: a disk that fills up mid-run, truncated and corrupted run-directory files.

A full disk is an ``OSError(ENOSPC)`` raised inside the one writer
(:func:`sumo_net.files.write_atomically`) once the run has written a few
chunks, in a real ``massgrade run`` process.  A corrupted file is a copy of
a real one cut in half, or with bytes in its middle overwritten.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from analysis.rundir import (
    EXPERIMENT_FILE, MANIFEST_FILE, RUN_FILE, STEPS_DIR, SUMMARY_FILE, TRUCKS_FILE, CorruptFileError, chunk_name,
    load_summary, read_experiment, read_manifest, read_run_record, read_steps, read_trucks, step_columns,
    truck_row_counts,
)
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.sim.checkpoints import latest_checkpoint, load_checkpoint
from small_runs import experiment_toml, massgrade_command

pytestmark = pytest.mark.sumo

EXPERIMENT = experiment_toml("faults", 3, estimators=("mffrls", "imm_ckf"), fleet={"n_trucks": 4},
                             run={"duration_s": 60.0, "rows_per_chunk": 400, "checkpoint_every_s": 0.0})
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
    command = (massgrade_command(*args) if full_after is None
               else [sys.executable, "-c", FULL_DISK_RUN, STEPS_DIR, str(full_after), *args])
    return subprocess.run(command, capture_output=True, text=True, timeout=300)


def test_a_full_disk_names_the_chunk_keeps_what_was_written_and_resume_finishes(experiment_file, uninterrupted_run,
                                                                                 tmp_path):
    assert len(read_manifest(uninterrupted_run)["chunks"]) > FULL_AFTER + 1
    out = tmp_path / "run"
    stopped = _massgrade("run", str(experiment_file), "--out", str(out), "--quiet", full_after=FULL_AFTER)
    assert stopped.returncode == 1
    chunk = out / STEPS_DIR / f"{read_manifest(uninterrupted_run)['chunks'][FULL_AFTER]}"
    assert stopped.stderr == f"massgrade: error: {chunk}: No space left on device\n"
    manifest = read_manifest(out)
    assert manifest["status"] != "complete" and len(manifest["chunks"]) == FULL_AFTER
    for name in manifest["chunks"]:  # every chunk written before the fault reads
        assert len(pd.read_parquet(out / STEPS_DIR / name)) > 0
    assert not chunk.exists() and not list(out.rglob(".*.tmp-*"))  # no half chunk left behind
    _state, loop_file = latest_checkpoint(out)
    step_index, _loop = load_checkpoint(loop_file)
    assert step_index > 0

    resumed = _massgrade("run", str(experiment_file), "--out", str(out), "--quiet", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / SUMMARY_FILE).read_bytes() == (uninterrupted_run / SUMMARY_FILE).read_bytes()
    for name in read_manifest(uninterrupted_run)["chunks"]:
        assert (out / STEPS_DIR / name).read_bytes() == (uninterrupted_run / STEPS_DIR / name).read_bytes()
    assert (out / MANIFEST_FILE).is_file()


def _corrupt(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    else:
        middle = len(data) // 2
        path.write_bytes(data[:middle - 200] + bytes(range(256)) * 2 + data[middle + 312:])


#: Every reader of a run directory, by the file it reads.
READERS = {"read_steps": read_steps, "truck_row_counts": truck_row_counts, "step_columns": step_columns,
           "read_trucks": read_trucks, "load_summary": load_summary, "read_manifest": read_manifest,
           "read_experiment": read_experiment, "read_run_record": read_run_record}
#: Each file and the readers that read it (a chunk: the steps readers; the manifest: all that list chunks).
FILES = {f"{STEPS_DIR}/{chunk_name(1)}": ["read_steps", "truck_row_counts"],
         f"{STEPS_DIR}/{chunk_name(0)}": ["read_steps", "truck_row_counts", "step_columns"],
         MANIFEST_FILE: ["read_steps", "truck_row_counts", "step_columns", "read_manifest"],
         TRUCKS_FILE: ["read_trucks"], SUMMARY_FILE: ["load_summary"], EXPERIMENT_FILE: ["read_experiment"],
         RUN_FILE: ["read_run_record"]}


@pytest.mark.parametrize("how", ["truncated", "overwritten"])
@pytest.mark.parametrize("name", sorted(FILES))
def test_every_reader_refuses_a_corrupted_file_naming_it(name, how, uninterrupted_run, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(uninterrupted_run, run_dir)
    _corrupt(run_dir / name, how)
    # A chunk's schema is in its footer, its truck ids in their own pages: overwritten pages elsewhere are found
    # by the readers that decode them (page checksums), so only read_steps must refuse an overwritten chunk.
    readers = FILES[name] if how == "truncated" or not name.startswith(STEPS_DIR) else ["read_steps"]
    for reader in readers:
        with pytest.raises(CorruptFileError) as refused:
            READERS[reader](run_dir)
        message = str(refused.value)
        assert message.startswith(f"{run_dir / name}: truncated or corrupted (") and "\n" not in message, message
    if name == SUMMARY_FILE:
        assert main(["summary", str(run_dir)]) == EXIT_BAD_INPUT
        err = capsys.readouterr().err
        assert err.startswith(f"massgrade: error: {run_dir / name}: truncated or corrupted") and err.count("\n") == 1


@pytest.mark.parametrize("damaged", ["last chunk", "manifest"])
def test_resume_starts_from_the_last_intact_checkpoint(damaged, experiment_file, uninterrupted_run, tmp_path):
    """A run stopped after three chunks, then its last chunk or its manifest corrupted: --resume still ends whole."""
    out = tmp_path / "run"
    assert _massgrade("run", str(experiment_file), "--out", str(out), "--quiet", full_after=3).returncode == 1
    assert read_manifest(out)["chunks"] == [chunk_name(k) for k in range(3)]
    _corrupt(out / (f"{STEPS_DIR}/{chunk_name(2)}" if damaged == "last chunk" else MANIFEST_FILE), "overwritten")
    _state, loop_file = latest_checkpoint(out)
    assert loop_file.name.endswith(f"{1 if damaged == 'last chunk' else 2:05d}.pkl")
    resumed = _massgrade("run", str(experiment_file), "--out", str(out), "--quiet", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert (out / SUMMARY_FILE).read_bytes() == (uninterrupted_run / SUMMARY_FILE).read_bytes()
