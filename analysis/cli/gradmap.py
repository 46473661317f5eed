"""``massgrade gradmap``: the fleet's grade map of one or more runs (analysis.gradmap)."""

from __future__ import annotations

import argparse


def _cmd_gradmap(args: argparse.Namespace) -> int:
    from analysis.gradmap import format_result, run_gradmap

    result = run_gradmap(args.run_dirs, args.estimator, args.segment_m, args.out)
    print(format_result(result))
    for path in result.files:
        print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``gradmap`` to the subcommands."""
    gradmap = sub.add_parser("gradmap", help="the fleet's grade map: every pass fused per segment, its accuracy "
                                             "against passes, the learned road as a SUMO net and edgeData")
    gradmap.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="run or batch directories on one network")
    gradmap.add_argument("--estimator", help="the slope estimator to map (default: the lowest mean slope RMSE of "
                                             "the first run that does not read the true mass)")
    gradmap.add_argument("--segment-m", type=float, default=50.0, help="segment length, m (default 50)")
    gradmap.add_argument("--out", help="output directory (default: RUN_DIR/gradmap of the first run)")
    gradmap.set_defaults(func=_cmd_gradmap)
