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
import sys
import time
from pathlib import Path

import psutil  # a dependency of dask.distributed
import pytest

from analysis.rundir import BATCH_FILE, MANIFEST_FILE, RUN_FILE, SUMMARY_FILE, read_manifest

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

EXPERIMENT = """
name = "loss"
seed = 5
[run]
duration_s = 60.0
rows_per_chunk = 400
checkpoint_every_s = 0.0
[fleet]
n_trucks = 4
[[estimators]]
name = "mffrls"
kind = "mffrls"
"""


def _massgrade(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "runner.cli.main", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _pool_worker(batch: subprocess.Popen) -> psutil.Process:
    """The batch's pool worker: a spawned child (not multiprocessing's resource tracker)."""
    workers = [child for child in psutil.Process(batch.pid).children(recursive=True)
               if "spawn_main" in " ".join(child.cmdline()) and "resource_tracker" not in " ".join(child.cmdline())]
    assert len(workers) == 1, workers
    return workers[0]


def _wait_for_chunks(batch_dir: Path, chunks: int, timeout_s: float = 240) -> Path:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for manifest in batch_dir.glob(f"*/{MANIFEST_FILE}"):
            try:
                if len(read_manifest(manifest.parent)["chunks"]) >= chunks:
                    return manifest.parent
            except ValueError:  # being replaced right now
                pass
        time.sleep(0.05)
    raise AssertionError(f"no run of {batch_dir} wrote {chunks} chunks in {timeout_s} s")


def test_a_killed_pool_worker_is_replaced_and_its_run_resumed(tmp_path):
    experiment = tmp_path / "loss.toml"
    experiment.write_text(EXPERIMENT)
    out = tmp_path / "batch"
    batch = _massgrade("batch", str(experiment), "--seeds", "5", "6", "--workers", "1", "--out", str(out))
    run_dir = _wait_for_chunks(out, 2)
    killed = _pool_worker(batch)
    os.kill(killed.pid, signal.SIGKILL)
    _stdout, stderr = batch.communicate(timeout=600)
    assert batch.returncode == 0, stderr
    record = json.loads((out / BATCH_FILE).read_text())
    assert [run["status"] for run in record["runs"]] == ["complete", "complete"], record
    assert json.loads((run_dir / RUN_FILE).read_text())["status"] == "complete"

    alone = tmp_path / "alone"
    single = _massgrade("run", str(experiment), "--out", str(alone), "--quiet")
    assert single.wait(timeout=600) == 0, single.stderr.read()
    assert (out / "loss-seed5" / SUMMARY_FILE).read_bytes() == (alone / SUMMARY_FILE).read_bytes()
