"""A batch whose process-pool worker is killed (SIGKILL) mid-run retries that run from its checkpoint and finishes.

Real ``massgrade batch`` and ``massgrade run`` processes; the worker is
found among the batch process's children and killed once its run has
written two chunks.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess

import psutil  # a dependency of dask.distributed
import pytest

from analysis.rundir import BATCH_FILE, MANIFEST_FILE, RUN_FILE, SUMMARY_FILE
from small_runs import experiment_toml, start_massgrade, wait_for_chunks

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

EXPERIMENT = experiment_toml("loss", 5, fleet={"n_trucks": 4},
                             run={"duration_s": 60.0, "rows_per_chunk": 400, "checkpoint_every_s": 0.0})


def _pool_worker(batch: subprocess.Popen) -> psutil.Process:
    """The batch's pool worker: a spawned child (not multiprocessing's resource tracker)."""
    workers = [child for child in psutil.Process(batch.pid).children(recursive=True)
               if "spawn_main" in " ".join(child.cmdline()) and "resource_tracker" not in " ".join(child.cmdline())]
    assert len(workers) == 1, workers
    return workers[0]


def test_a_killed_pool_worker_is_replaced_and_its_run_resumed(experiment_file, uninterrupted_run, tmp_path):
    out = tmp_path / "batch"
    batch = start_massgrade("batch", str(experiment_file), "--seeds", "5", "6", "--workers", "1", "--out", str(out))
    run_dir = wait_for_chunks(out, 2, f"*/{MANIFEST_FILE}")
    killed = _pool_worker(batch)
    os.kill(killed.pid, signal.SIGKILL)
    _stdout, stderr = batch.communicate(timeout=600)
    assert batch.returncode == 0, stderr
    record = json.loads((out / BATCH_FILE).read_text())
    assert [run["status"] for run in record["runs"]] == ["complete", "complete"], record
    assert json.loads((run_dir / RUN_FILE).read_text())["status"] == "complete"
    assert (out / "loss-seed5" / SUMMARY_FILE).read_bytes() == (uninterrupted_run / SUMMARY_FILE).read_bytes()
