"""``massgrade budget``: each estimator's error by sensor error source, and its floors."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from analysis.report.budget import BUDGET_DIR


def _cmd_budget(args: argparse.Namespace) -> int:
    from analysis.report.budget import write_budget
    from analysis.rundir import read_experiment
    from runner.execute.budget import error_budget

    run_dir = Path(args.run_dir)
    budget = error_budget(run_dir, args.estimator, args.source, workers=args.workers, progress=not args.quiet)
    out = Path(args.out) if args.out else run_dir / BUDGET_DIR
    written = write_budget(budget.table, out, read_experiment(run_dir)["run_id"])
    print(f"massgrade: budget of {len(budget.sources)} source(s) ({', '.join(budget.sources)}) -> "
          f"{', '.join(str(p) for p in written)}")
    if not budget.summary_check:
        print("massgrade: the 'all' row differs from the run's summary.parquet: the re-synthesized frames are not "
              "the recorded ones (was the run recorded by another massgrade version?)")
        return 1
    print("the 'all' row equals the run's summary")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``budget`` to the subcommands."""
    budget = sub.add_parser("budget", help="each estimator's error by sensor error source, its model and batch "
                                           "floors (re-synthesized sensors, without SUMO)")
    budget.add_argument("run_dir")
    budget.add_argument("--estimator", nargs="+", metavar="NAME", help="variants of the run (default: all)")
    budget.add_argument("--source", nargs="+", metavar="NAME",
                        help="error sources: a group (torque, wheel, accelerometer, ...), a member (torque.gain), "
                             "faults or one fault kind (faults.outlier, faults.burst, ...) "
                             "(default: every group with an error in the run, then faults)")
    budget.add_argument("--out", help=f"output directory (default: RUN_DIR/{BUDGET_DIR})")
    budget.add_argument("--workers", type=int, default=min(4, os.cpu_count() or 1),
                        help="processes the cases run in (default: the cores, at most 4)")
    budget.add_argument("--quiet", action="store_true", help="no progress bar")
    budget.set_defaults(func=_cmd_budget)
