"""``massgrade map``: accuracy per road segment (tables, SUMO edgeData) and maps of a run."""

from __future__ import annotations

import argparse

from sumo_net import arguments


def _cmd_map(args: argparse.Namespace) -> int:
    from analysis.maps.maps import format_edge_table
    from analysis.maps.pooled import pooled_map

    segment = {"segment_m": args.segment_m} if args.segment_m is not None else {}
    result = pooled_map(args.run_dir, args.route, args.estimators, args.out, args.quantity, args.bin_m, args.metric,
                     **segment)
    print(format_edge_table(result.edges, args.quantity))
    for path in result.files:
        print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``map`` to the subcommands."""
    from analysis.metrics.registry import metrics_of

    maps = sub.add_parser("map", help="accuracy per edge and segment (CSV, SUMO edgeData), network and "
                                      "elevation maps (PNG)")
    maps.add_argument("run_dir", nargs="+", metavar="RUN_DIR",
                      help="a run directory, or several run or batch directories of one network: the map pooled "
                           "over their runs (then --out, unless one batch directory)")
    maps.add_argument("--estimator", "--estimators", dest="estimators", nargs="+", metavar="NAME",
                      help="estimator variants (default: all of the run); each one named also gets its own network PNG")
    maps.add_argument("--metric", default="rmse",
                      help=f"what colours the network: {', '.join(metrics_of('map'))} (default rmse)")
    maps.add_argument("--route", nargs="+", help="routes to map (default: all of the scenario)")
    maps.add_argument("--quantity", default="slope", help="slope (default) or mass: what the PNGs show")
    maps.add_argument("--segment-m", type=arguments.positive_float,
                      help="segment length of segments.csv and the elevation profiles, m (default 50)")
    maps.add_argument("--bin-m", type=arguments.positive_float,
                      help="station bin of the along-route error, m (default: length/200)")
    maps.add_argument("--out", help="output directory (default: RUN_DIR/maps)")
    maps.set_defaults(func=_cmd_map)
