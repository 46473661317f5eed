"""``massgrade compare``: variant against variant over one or more runs."""

from __future__ import annotations

import argparse


def _cmd_compare(args: argparse.Namespace) -> int:
    from analysis.compare import PairedComparison, compare_runs, format_comparison

    a, b = args.estimators
    print(format_comparison(compare_runs(args.run_dirs, a, b, args.quantity, PairedComparison(seed=args.seed))))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``compare`` to the subcommands."""
    quantities = ("slope", "mass")
    compare = sub.add_parser("compare", help="paired per-truck comparison of two variants over one or more runs")
    compare.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    compare.add_argument("--estimators", nargs=2, required=True, metavar=("A", "B"))
    compare.add_argument("--quantity", choices=quantities, default="slope")
    compare.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    compare.set_defaults(func=_cmd_compare)
