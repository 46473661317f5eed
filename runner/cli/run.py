"""``massgrade run`` and ``massgrade summary``: one experiment, its fleet table."""

from __future__ import annotations

import argparse
from datetime import datetime
from pathlib import Path

from analysis.metrics.summary import fleet_table, format_fleet_table
from analysis.rundir import EXPERIMENT_FILE, STEPS_DIR, SUMMARY_FILE, chunk_paths, load_summary, read_experiment
from runner.cli.exit_codes import EXIT_INTERRUPTED
from runner.experiment.schema import load_experiment


def _cmd_run(args: argparse.Namespace) -> int:
    from runner.execute.run import run_experiment

    experiment = load_experiment(args.experiment)
    out = Path(args.out) if args.out else Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
    print(f"massgrade: experiment {experiment.name} ({experiment.source}), run id {experiment.run_id}")
    print(
        f"massgrade: {experiment.fleet.n_trucks} trucks, {experiment.run.duration_s:.0f} s simulated at "
        f"{experiment.run.step_s} s, {len(experiment.estimators)} estimator variants -> {out}"
    )
    if args.resume and not args.out:
        raise ValueError("--resume needs --out DIR: the run directory to continue")
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: is a file, not a run directory")
    result = run_experiment(experiment, out, progress=not args.quiet, resume=args.resume)
    o = result.outcome
    rate = o.truck_steps / o.wall_s if o.wall_s else 0.0
    print(f"\nsimulated {o.last_t_s:.0f} s, {o.truck_steps} truck-steps in {o.wall_s:.1f} s "
          f"({rate:,.0f} truck-steps/s)")
    totals = o.trouble.totals()
    print(
        f"SUMO trouble: {totals['teleports']} teleports, {totals['emergency_stops']} emergency stops, "
        f"{totals['collisions']} collisions, {len(o.removed_early)} removed early, {o.not_departed} not departed"
    )
    print("\nfleet summary (errors after the warm-up of each truck):")
    print(format_fleet_table(result.fleet, experiment.scoring.converged_tolerance))
    print(f"\nwrote {out}/{SUMMARY_FILE}, {out}/{STEPS_DIR}/ ({len(chunk_paths(out))} chunks)")
    if o.interrupted:
        print(f"massgrade: stopped by {o.interrupted} at t = {o.last_t_s:.1f} s; chunks up to there are in "
              f"{out}/{STEPS_DIR}")
        again = f"massgrade run {args.experiment or ''} --out {out} --resume".replace("  ", " ")
        print(f"massgrade: continue with: {again}")
        return EXIT_INTERRUPTED
    return 0


def _cmd_summary(args: argparse.Namespace) -> int:
    run_dir = Path(args.run_dir)
    summary = load_summary(run_dir)
    has_scoring = (run_dir / EXPERIMENT_FILE).is_file()  # a batch directory has none: its runs' default applies
    tolerance = read_experiment(run_dir)["scoring"]["converged_tolerance"] if has_scoring else 0.05
    print(format_fleet_table(fleet_table(summary), tolerance))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``summary`` to the subcommands."""
    run = sub.add_parser("run", help="run an experiment (default: the built-in one) and print the fleet summary")
    run.add_argument("experiment", nargs="?", help="experiment TOML file (default: built-in default experiment)")
    run.add_argument("--out", help="run directory (default: runs/<timestamp>)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.add_argument("--resume", action="store_true", help="continue the stopped run in --out from its checkpoint")
    run.set_defaults(func=_cmd_run)

    summary = sub.add_parser("summary", help="print the fleet summary of a finished run")
    summary.add_argument("run_dir")
    summary.set_defaults(func=_cmd_summary)
