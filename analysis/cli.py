"""The analysis subcommands: ``map``, ``conditions``, ``compare``."""

from __future__ import annotations

import argparse


def _cmd_map(args: argparse.Namespace) -> int:
    from analysis.maps import format_edge_table, run_map

    table, written = run_map(args.run_dir, args.route, args.estimators, args.out, args.quantity, args.bin_m)
    print(format_edge_table(table))
    for path in written:
        print(f"wrote {path}")
    return 0


def _cmd_conditions(args: argparse.Namespace) -> int:
    from analysis.conditions import format_condition_table, run_conditions

    table, path = run_conditions(args.run_dir, args.estimators, args.out)
    print(format_condition_table(table))
    print(f"wrote {path}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from analysis.compare import PairedComparison, compare_runs, format_comparison

    a, b = args.estimators
    print(format_comparison(compare_runs(args.run_dirs, a, b, args.quantity, PairedComparison(seed=args.seed))))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``map``, ``conditions`` and ``compare`` to the subcommands."""
    quantities = ("slope", "mass")
    maps = sub.add_parser("map", help="per-edge accuracy table (CSV) and accuracy maps per route (PNG)")
    maps.add_argument("run_dir")
    maps.add_argument("--route", nargs="+", help="routes to map (default: all of the scenario)")
    maps.add_argument("--estimators", nargs="+", help="estimator variants (default: all of the run)")
    maps.add_argument("--quantity", choices=quantities, default="slope", help="what the PNGs show (default slope)")
    maps.add_argument("--bin-m", type=float, help="station bin of the along-route panel, m (default: length/200)")
    maps.add_argument("--out", help="output directory (default: RUN_DIR/maps)")
    maps.set_defaults(func=_cmd_map)
    conditions = sub.add_parser("conditions", help="accuracy per driving condition (CSV and table)")
    conditions.add_argument("run_dir")
    conditions.add_argument("--estimators", nargs="+", help="estimator variants (default: all of the run)")
    conditions.add_argument("--out", help="CSV path (default: RUN_DIR/conditions.csv)")
    conditions.set_defaults(func=_cmd_conditions)
    compare = sub.add_parser("compare", help="paired per-truck comparison of two variants over one or more runs")
    compare.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    compare.add_argument("--estimators", nargs=2, required=True, metavar=("A", "B"))
    compare.add_argument("--quantity", choices=quantities, default="slope")
    compare.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    compare.set_defaults(func=_cmd_compare)
