"""``massgrade batch``: every grid point of the experiments in worker processes, one dataset."""

from __future__ import annotations

import argparse
import signal
import sys
from contextlib import contextmanager, nullcontext
from pathlib import Path
from collections.abc import Iterator

from analysis.metrics.summary import fleet_table, format_fleet_table
from runner.cli.exit_codes import EXIT_INTERRUPTED
from sumo_net import arguments


@contextmanager
def _sigterm_stops() -> Iterator[None]:
    """SIGTERM stops the batch as Ctrl-C does (the pool shuts down: no run is left without its parent)."""

    def stop(_signum, _frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _cmd_batch(args: argparse.Namespace) -> int:
    from analysis.rundir import BATCH_FILE, DATASET_DIR, RUN_COLUMN, RUN_FILE, SUMMARY_FILE
    from runner.execute.batch import dask_executor, execute_batch, plan_batch

    out = Path(args.out)
    items = plan_batch(args.experiments or [None], args.seeds, out)
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} worker processes"
    try:
        with _sigterm_stops(), dask_executor(args.scheduler) if args.scheduler else nullcontext() as executor:
            print(f"massgrade: {len(items)} runs on {where} -> {out}")
            outcome = execute_batch(items, out, executor=executor, workers=args.workers, progress=True)
    except KeyboardInterrupt:
        print("\nmassgrade: batch stopped; the runs complete so far are kept, the same command resumes it",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"massgrade: ran {len(outcome.ran)} runs ({len(outcome.failures)} failed), skipped "
          f"{len(outcome.skipped)} already complete with the same config hash")
    for name in outcome.changed:
        print(f"  re-ran {name}: it was complete, but with another config hash (the experiment was edited)")
    if not outcome.summary.empty:
        print(f"\npooled fleet summary of {outcome.summary[RUN_COLUMN].nunique()} runs:")
        tolerance = items[0].experiment.scoring.converged_tolerance
        print(format_fleet_table(fleet_table(outcome.summary), tolerance))
    print(f"\nwrote {out}/{SUMMARY_FILE}, {out}/{BATCH_FILE}, {out}/{DATASET_DIR}/{{summary,steps}}/run=<run>/")
    if outcome.failures:
        print(f"\nmassgrade: {len(outcome.failures)} of {len(items)} runs failed (see <run>/{RUN_FILE}):")
        for failure in outcome.failures:
            print(f"  {failure.name}: {failure.error}")
        return 1
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``batch`` to the subcommands."""
    batch = sub.add_parser(
        "batch", help="run every grid point of the experiments in worker processes (resumes); one dataset")
    batch.add_argument("experiments", nargs="*", help="experiment TOML files, [grid] expanded "
                       "(default: the built-in default)")
    batch.add_argument("--seeds", type=arguments.seed, nargs="+",
                       help="seed axis replacing each file's own seed or [grid] seed")
    batch.add_argument("--workers", type=arguments.positive_int, default=2, help="worker processes (one SUMO each); "
                       "ignored with --scheduler")
    batch.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (e.g. tcp://host:8786); "
                       "its workers need one thread each: dask worker ADDRESS --nthreads 1")
    batch.add_argument("--out", required=True, help="batch directory: one run directory per grid point")
    batch.set_defaults(func=_cmd_batch)
