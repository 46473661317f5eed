"""``massgrade replay`` and ``massgrade estimate``: estimators on recorded frames and on users' logs."""

from __future__ import annotations

import argparse
from pathlib import Path

from runner.experiment import load_experiment


def _cmd_replay(args: argparse.Namespace) -> int:
    import numpy as np

    from runner.logs import replay_run

    recorded, replayed = replay_run(Path(args.run_dir))
    differing = [
        c for c in recorded.columns
        if not np.array_equal(recorded[c].to_numpy(), replayed[c].to_numpy(), equal_nan=True)
    ]
    print(f"replayed {len(recorded)} truck-steps, {len(recorded.columns)} estimate columns")
    if differing:
        print(f"massgrade: {len(differing)} column(s) differ from the recording: {', '.join(differing)}")
        return 1
    print("every estimate is bit-identical to the recording")
    return 0


def _cmd_estimate(args: argparse.Namespace) -> int:
    from runner.atomic import write_parquet
    from runner.logs import check_log, estimate_log, read_table, sample_time, vehicle_rows

    import pyarrow as pa

    log = check_log(read_table(args.log), args.log)
    vehicles = vehicle_rows(read_table(args.vehicles), args.vehicles)
    variants = load_experiment(args.experiment).estimators
    dt = sample_time(log, args.log)
    estimates = estimate_log(log, vehicles, variants, dt)
    write_parquet(Path(args.out), pa.Table.from_pandas(estimates, preserve_index=False))
    last = estimates.groupby("truck_id").tail(1).set_index("truck_id")
    shown = [c for c in last.columns if c.endswith((".mass_kg", ".slope_rad"))]
    print(f"{len(log)} samples of {log['truck_id'].nunique()} trucks at {dt:g} s; last estimates:")
    print(last[shown].T.to_string(float_format=lambda x: f"{x:.4g}"))
    print(f"wrote {args.out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``replay`` and ``estimate`` to the subcommands."""
    replay = sub.add_parser("replay", help="re-run a run's estimators on its recorded sensor frames and compare")
    replay.add_argument("run_dir")
    replay.set_defaults(func=_cmd_replay)

    estimate = sub.add_parser("estimate", help="run the estimators on your own sensor log")
    estimate.add_argument("log", help="log file (.csv or .parquet), columns as in the README 'Log format'")
    estimate.add_argument("--vehicles", required=True, help="vehicle table (.csv or .parquet), one row per truck_id")
    estimate.add_argument("--experiment", help="experiment TOML whose [[estimators]] to run (default: all)")
    estimate.add_argument("--out", required=True, help="output parquet: t_s, truck_id, <variant>.<output>")
    estimate.set_defaults(func=_cmd_estimate)
