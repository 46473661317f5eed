"""``make bench``: speed-up of a batch on 2 worker processes against 1, in the same invocation.

A batch of ``--runs`` seeds of the built-in default experiment, resized to
``--trucks`` trucks and ``--duration-s`` simulated seconds (every estimator
variant, the paper's faults), runs into a fresh directory with one worker and
then into another with two.  Each timing is the wall time of
:func:`runner.execute.batch.execute_batch`, spawning the pool included (each spawned
process imports libsumo, numpy and the estimators once).  The output ends
with::

    workers=1 runs=4 wall_s=… runs_per_s=… mean_loop_wall_s=…
    workers=2 runs=4 wall_s=… runs_per_s=… mean_loop_wall_s=…
    pooled summaries on 1 and 2 workers: equal; load average after: …
    speedup=… (target >= 1.8)

The two batches' pooled summaries must be equal (a run's result does not
depend on the worker count); the bench says so or fails.  Two runs at once
share the machine's cores, memory bandwidth and disk with anything else
running, so the speed-up is at most 2 on 2 cores and lower on a busy machine.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import pandas as pd

from analysis.rundir import read_run_record
from runner.execute.batch import BatchItem, batch_items, execute_batch
from runner.experiment.schema import read_experiment_document
from runner.experiment.grid import expand_grid, with_value

#: Speed-up the batch should reach on 2 workers against 1.
TARGET_SPEEDUP = 1.8


def bench_items(out_dir: Path, runs: int, trucks: int, duration_s: float) -> list[BatchItem]:
    """``runs`` seeds of the default experiment with ``trucks`` trucks for ``duration_s``, into ``out_dir``."""
    doc, source, base = read_experiment_document(None)
    doc = with_value(with_value(doc, "fleet.n_trucks", trucks, source), "run.duration_s", duration_s, source)
    doc = with_value(doc, "name", "bench_batch", source)
    return batch_items(expand_grid(doc, source, base, seeds=list(range(1, runs + 1))), out_dir)


def time_batch(out_dir: Path, workers: int, runs: int, trucks: int,
               duration_s: float) -> tuple[float, float, pd.DataFrame]:
    """One batch on ``workers`` processes into the fresh ``out_dir``.

    Returns
    -------
    wall_s : float
        Wall seconds of the batch, spawning the pool included.
    mean_loop_s : float
        Mean over its runs of the simulation loop's own wall time (``run.json``
        ``wall_s``): longer on 2 workers than on 1 where the two runs slow each
        other down (shared cores, memory bandwidth, other load).
    summary : DataFrame
        The pooled summary.

    Raises
    ------
    RuntimeError
        A run failed.
    """
    items = bench_items(out_dir, runs, trucks, duration_s)
    start = time.perf_counter()
    outcome = execute_batch(items, out_dir, workers=workers)
    wall = time.perf_counter() - start
    if outcome.failures or outcome.skipped:
        raise RuntimeError(f"{out_dir}: the bench batch must run everything afresh: {outcome}")
    mean_loop = sum(read_run_record(item.run_dir)["wall_s"] for item in items) / len(items)
    return wall, mean_loop, outcome.summary


def main(argv: list[str] | None = None) -> int:
    """Time the batch on 1 and on 2 workers and print the speed-up."""
    parser = argparse.ArgumentParser(prog="python -m runner.bench.batch", description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=4, help="runs in the batch (seeds), >= 4 for the target")
    parser.add_argument("--trucks", type=int, default=16, help="trucks per run")
    parser.add_argument("--duration-s", type=float, default=600.0, help="simulated seconds per run")
    parser.add_argument("--out", help="directory for the two batches (default: a temporary one, removed)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        root = Path(args.out or tmp)
        print(f"batch of {args.runs} runs ({args.trucks} trucks, {args.duration_s:g} s simulated each) "
              f"on 1 worker, then on 2, into {root}; load average before: {os.getloadavg()[0]:.2f}")
        walls, summaries = {}, {}
        for workers in (1, 2):
            walls[workers], mean_loop, summaries[workers] = time_batch(
                root / f"workers{workers}", workers, args.runs, args.trucks, args.duration_s)
            print(f"workers={workers} runs={args.runs} wall_s={walls[workers]:.1f} "
                  f"runs_per_s={args.runs / walls[workers]:.4f} mean_loop_wall_s={mean_loop:.1f}", flush=True)
    pd.testing.assert_frame_equal(summaries[1], summaries[2])
    speedup = walls[1] / walls[2]
    print(f"pooled summaries on 1 and 2 workers: equal; load average after: {os.getloadavg()[0]:.2f} "
          f"({os.cpu_count()} cores; other processes' load lowers the speed-up)")
    print(f"speedup={speedup:.2f} (target >= {TARGET_SPEEDUP})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
