"""``massgrade report``: report.md and report.html of a run, with its tables and figures."""

from __future__ import annotations

import argparse
import time

from sumo_net import arguments


def _cmd_report(args: argparse.Namespace) -> int:
    from analysis.report.report import write_report

    start = time.perf_counter()
    written = write_report(args.run_dir, args.out, args.seed, maps=not args.no_maps)
    print(f"wrote {written[0]}, {written[1]} and {len(written) - 2} files they use "
          f"in {time.perf_counter() - start:.1f} s")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``report`` to the subcommands."""
    report = sub.add_parser("report", help="report.md and report.html of a run: facts, fleet table, comparison, "
                                           "estimates over time, driving conditions, maps")
    report.add_argument("run_dir")
    report.add_argument("--out", help="output directory (default: RUN_DIR)")
    report.add_argument("--seed", type=arguments.seed, default=0, help="bootstrap seed (default 0)")
    report.add_argument("--no-maps", action="store_true", help="leave out the maps (the slowest part)")
    report.set_defaults(func=_cmd_report)
