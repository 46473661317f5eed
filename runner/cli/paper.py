"""``massgrade paper``: the paper's experiments on the bench, tabulated against the paper."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_net import arguments


def _cmd_paper(args: argparse.Namespace) -> int:
    from runner.paper.cases import SENSOR_SETTINGS, experiment_paths, select_cases
    from runner.paper.run import run_paper

    out = Path(args.out)
    cases = select_cases(args.cases)
    print(f"massgrade: {len(experiment_paths(cases))} paper experiments ({len(cases)} cases x "
          f"{'/'.join(SENSOR_SETTINGS)} sensors), {args.workers} workers -> {out}")
    run_paper(out, workers=args.workers, cases=cases)
    print((out / "paper_tables.md").read_text())
    print(f"wrote {out}/paper_tables.csv, {out}/paper_tables.md, {out}/paper_report.md, {out}/figures/")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """The ``paper`` subcommand: the paper's experiments and tables."""
    paper = sub.add_parser("paper", help="run Liu 2025's experiments on the bench: tables, figures and a report "
                           "against the paper")
    paper.add_argument("--out", default="runs/paper", help="batch directory (default runs/paper; resumes)")
    paper.add_argument("--workers", type=arguments.positive_int, default=2, help="worker processes (one SUMO each)")
    paper.add_argument("--cases", nargs="+", help="cases to run (default all: mass_micro mass_normal "
                       "slope_straight slope_coupled)")
    paper.set_defaults(func=_cmd_paper)
