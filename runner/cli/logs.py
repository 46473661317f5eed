"""``massgrade replay`` and ``massgrade estimate``: estimators on a run's recorded frames and on a vehicle's log."""

from __future__ import annotations

import argparse
from pathlib import Path

from sumo_net import arguments


def _variants(path: str | None):
    """The ``--estimators`` file's variants, or None when not given."""
    from runner.experiment.estimators_file import read_estimators

    return None if path is None else read_estimators(path)


def _cmd_replay(args: argparse.Namespace) -> int:
    from analysis.metrics.summary import fleet_table, format_fleet_table
    from analysis.rundir import load_summary, read_experiment
    from runner.execute.replay import replay_run

    outcome = replay_run(Path(args.run_dir), _variants(args.estimators), args.out, args.grade_map)
    print(f"replayed {outcome.truck_steps} truck-steps in {outcome.wall_s:.1f} s "
          f"({outcome.truck_steps_per_s:,.0f} truck-steps/s) -> {outcome.out_dir}")
    summary = load_summary(outcome.out_dir)
    tolerance = read_experiment(outcome.out_dir)["scoring"]["converged_tolerance"]
    print(format_fleet_table(fleet_table(summary), tolerance))
    if outcome.checked:
        print(f"{len(outcome.checked)} variant(s) as recorded: {', '.join(outcome.checked)}")
    if outcome.differing:
        differing = ", ".join(outcome.differing)
        print(f"massgrade: {len(outcome.differing)} column(s) differ from the recording: {differing}")
        return 1
    if outcome.checked:
        print("every estimate of these is bit-identical to the recording")
    return 0


def _cmd_estimate(args: argparse.Namespace) -> int:
    from runner.logs.user_log import estimate_vehicle_log

    result = estimate_vehicle_log(args.log, args.vehicle, _variants(args.estimators), Path(args.out),
                                  warmup_s=args.warmup_s, max_gap_s=args.max_gap_s,
                                  altitude_window_m=args.altitude_window_m)
    print(result.report())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``replay`` and ``estimate`` to the subcommands."""
    replay = sub.add_parser("replay", help="re-run estimator variants on a run's recorded sensor frames, without SUMO")
    replay.add_argument("run_dir")
    replay.add_argument("--estimators", help="TOML with [[estimators]] tables (default: the run's own variants)")
    replay.add_argument("--out", help="output run directory (default: RUN_DIR/replay-<hash of the variants>)")
    replay.add_argument("--grade-map", metavar="PATH", help="a grade_map.parquet (massgrade gradmap) whose slope "
                        "under each recorded truck the frames carry, for the map-aided kinds")
    replay.set_defaults(func=_cmd_replay)

    estimate = sub.add_parser("estimate", help="run the estimators on one vehicle's recorded log")
    estimate.add_argument("log", help="log file (.csv or .parquet), columns as in the README 'Log format'")
    estimate.add_argument("--vehicle", required=True, help="vehicle file (TOML, SI units), keys as in the README")
    estimate.add_argument("--estimators", help="TOML with [[estimators]] tables (default: every registered kind)")
    estimate.add_argument("--out", required=True, help="output directory: estimates.parquet (and scores.csv)")
    estimate.add_argument("--warmup-s", type=arguments.non_negative_float, default=60.0,
                          help="seconds left out of the scores (default 60)")
    estimate.add_argument("--max-gap-s", type=arguments.positive_float, default=None,
                          help="longer sample gaps break the wheel-speed difference (default 5 x median interval)")
    estimate.add_argument("--altitude-window-m", type=arguments.positive_float, default=50.0,
                          help="road distance over which altitude_m is differentiated (default 50 m)")
    estimate.set_defaults(func=_cmd_estimate)
