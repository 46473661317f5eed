"""``massgrade conditions``: accuracy per driving condition of a run."""

from __future__ import annotations

import argparse


def _cmd_conditions(args: argparse.Namespace) -> int:
    from analysis.conditions import format_condition_table, run_conditions

    table, path = run_conditions(args.run_dir, args.estimators, args.out)
    print(format_condition_table(table))
    print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``conditions`` to the subcommands."""
    conditions = sub.add_parser("conditions", help="accuracy per driving condition (CSV and table)")
    conditions.add_argument("run_dir")
    conditions.add_argument("--estimators", nargs="+", help="estimator variants (default: all of the run)")
    conditions.add_argument("--out", help="CSV path (default: RUN_DIR/conditions.csv)")
    conditions.set_defaults(func=_cmd_conditions)
