"""``massgrade batch``: experiments x seeds in worker processes, one pooled summary."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.summary import fleet_table, format_fleet_table
from runner.experiment import load_experiment


def _cmd_batch(args: argparse.Namespace) -> int:
    from runner.batch import is_complete, plan_batch, run_batch

    items = plan_batch(args.experiments or [None], args.seeds, Path(args.out))
    done = [item for item in items if is_complete(item.run_dir)]
    print(f"massgrade: {len(items)} runs, {len(done)} already complete, {args.workers} workers -> {args.out}")
    summary = run_batch(items, Path(args.out), workers=args.workers)
    print(f"\npooled fleet summary of {summary['run_id'].nunique()} runs:")
    tolerance = load_experiment(items[0].experiment_path).scoring.converged_tolerance
    print(format_fleet_table(fleet_table(summary), tolerance))
    print(f"\nwrote {args.out}/summary.parquet")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``batch`` to the subcommands."""
    batch = sub.add_parser("batch", help="run experiments x seeds in worker processes (resumes); pooled summary")
    batch.add_argument("experiments", nargs="*", help="experiment TOML files (default: the built-in default)")
    batch.add_argument("--seeds", type=int, nargs="+", help="seeds to run each experiment with (default: its own)")
    batch.add_argument("--workers", type=int, default=2, help="worker processes (one SUMO each)")
    batch.add_argument("--out", required=True, help="batch directory: one run directory per (experiment, seed)")
    batch.set_defaults(func=_cmd_batch)
