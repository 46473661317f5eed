"""``massgrade map``: per-edge accuracy and accuracy maps of a run."""

from __future__ import annotations

import argparse


def _cmd_map(args: argparse.Namespace) -> int:
    from analysis.maps import format_edge_table, run_map

    table, written = run_map(args.run_dir, args.route, args.estimators, args.out, args.quantity, args.bin_m)
    print(format_edge_table(table))
    for path in written:
        print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``map`` to the subcommands."""
    quantities = ("slope", "mass")
    maps = sub.add_parser("map", help="per-edge accuracy table (CSV) and accuracy maps per route (PNG)")
    maps.add_argument("run_dir")
    maps.add_argument("--route", nargs="+", help="routes to map (default: all of the scenario)")
    maps.add_argument("--estimators", nargs="+", help="estimator variants (default: all of the run)")
    maps.add_argument("--quantity", choices=quantities, default="slope", help="what the PNGs show (default slope)")
    maps.add_argument("--bin-m", type=float, help="station bin of the along-route panel, m (default: length/200)")
    maps.add_argument("--out", help="output directory (default: RUN_DIR/maps)")
    maps.set_defaults(func=_cmd_map)
