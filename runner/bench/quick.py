"""``make bench-quick``: the speed of the estimators on every path, in one process, in a few minutes.

First the kernels are compiled or loaded from numba's cache (reported on
its own line, so that no timing below includes it), then::

    estimate samples_per_s=… variants=…          # one vehicle, a synthetic 1-day 10 Hz log, every default variant
    replay truck_steps_per_s=… live_truck_steps_per_s=… speedup=…   # the default experiment
    N=48 bare=… full=… ratio=…
    N=1000 bare=… full=… ratio=…
    estimator=imm_ckf N=1000 truck_steps_per_s=… reference=… speedup=…
    analysis trucks=200 sim_s=1800 loop_s=… analysis_s=… ratio=… scores_s=… report_s=… cpu_ratio=…

* ``estimate``: :func:`runner.logs.user_log.estimate_vehicle_log` on a
  parquet log of 864 000 samples (reading, estimating, writing), per second
  of its wall time.
* ``replay``: the default experiment run live without its report, then
  replayed (:func:`runner.execute.replay.replay_run`); each rate is its
  ``run.json`` truck-steps over the wall time (the loop's, the replay's).
* ``N=…``: :func:`runner.bench.loop.bench_loop`.
* ``estimator=imm_ckf``: :func:`runner.bench.estimators.run_benchmark` at
  N = 1000 against the filterpy twin.
* ``analysis``: :func:`runner.bench.analysis.bench_analysis`, the analysis of a 200-truck,
  30-minute run against its loop (the longest part; ``--no-analysis`` leaves it out).

The machine is noisy: compare ratios, not absolute rates, between runs.
Indented lines before the results say what each took.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from estimators.bank import default_variants
from estimators.kernels import backend
from estimators.kernels.warm import warm_up
from estimators.synthetic import paper_truck, synthesize
from runner.bench.analysis import analysis_line, bench_analysis
from runner.bench.estimators import run_benchmark
from runner.bench.loop import bench_loop
from runner.execute.replay import replay_run
from runner.execute.run import run_experiment
from runner.experiment.schema import load_experiment
from runner.logs.user_log import estimate_vehicle_log

#: One day at 10 Hz.
DAY_S, LOG_DT_S = 86_400.0, 0.1


def write_day_log(path: Path, duration_s: float = DAY_S) -> int:
    """A synthetic log of one 12 t truck in the ``massgrade estimate`` columns (parquet); its row count.

    Speed 12 ± 4 m/s, grade ±3 %, curves of 150 m radius every few minutes, a_sen,
    speed and torque noise (:func:`estimators.synthetic.synthesize`).
    """
    log = synthesize(paper_truck(1, 12_000.0), duration_s, LOG_DT_S,
                     speed=lambda t: 12.0 + 4.0 * np.sin(t / 90.0), slope=lambda t: 0.03 * np.sin(t / 400.0),
                     curvature=lambda t: np.sin(t / 180.0) / 150.0, accel_noise_std=0.02, speed_noise_std=0.003,
                     torque_noise_rel=0.01, seed=1)
    column = {name: values[:, 0] for name, values in log.signals.items()}
    table = pd.DataFrame({
        "time_s": np.round(np.arange(len(column["wheel_speed_mps"])) * LOG_DT_S, 6),
        "speed_mps": column["wheel_speed_mps"], "accel_mps2": column["accel_long_mps2"],
        "engine_torque_nm": column["engine_torque_Nm"], "gear_ratio": column["gear_ratio"],
        "yaw_rate_radps": column["yaw_rate_radps"], "steer_angle_rad": column["steering_angle_rad"],
        "mass_ref_kg": 12_000.0, "slope_ref_deg": np.degrees(log.truth["slope_rad"][:, 0]),
    })
    table.to_parquet(path, index=False)
    return len(table)


def bench_estimate(workdir: Path) -> dict:
    """Samples per second of ``massgrade estimate`` on the synthetic day log, every default variant."""
    log_path, vehicle_path = workdir / "day.parquet", workdir / "vehicle.toml"
    samples = write_day_log(log_path)
    vehicle_path.write_text("# the rigid truck's defaults\n", encoding="utf-8")
    start = time.perf_counter()
    estimate_vehicle_log(log_path, vehicle_path, None, workdir / "estimate")
    wall_s = time.perf_counter() - start
    print(f"  estimate: {samples} samples in {wall_s:.1f} s", flush=True)
    return {"samples_per_s": samples / wall_s, "variants": len(default_variants())}


def bench_replay(workdir: Path) -> dict:
    """Truck-steps per second of the default experiment live and replayed, and their ratio."""
    experiment = load_experiment(None)
    experiment = dataclasses.replace(experiment, run=dataclasses.replace(experiment.run, report=False))
    run_dir = workdir / "default"
    run_experiment(experiment, run_dir, progress=False)
    live = json.loads((run_dir / "run.json").read_text())
    outcome = replay_run(run_dir, out_dir=workdir / "replay")
    live_rate = live["truck_steps"] / live["wall_s"]
    print(f"  replay: {outcome.truck_steps} truck-steps in {outcome.wall_s:.1f} s, live loop {live['wall_s']:.1f} s; "
          f"{len(outcome.differing)} column(s) differ from the recording", flush=True)
    return {"replay": outcome.truck_steps_per_s, "live": live_rate, "speedup": outcome.truck_steps_per_s / live_rate}


def main(argv: list[str] | None = None) -> int:
    """Warm the kernels up, then print the lines of the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m runner.bench.quick", description=__doc__.splitlines()[0])
    parser.add_argument("--loop-steps", type=int, default=300, help="timed steps per loop phase")
    parser.add_argument("--no-analysis", dest="analysis", action="store_false",
                        help="leave out the analysis line (its 200-truck, 30-minute run takes the longest)")
    args = parser.parse_args(argv)
    warm = warm_up()
    print(f"kernels backend={backend()} warm_up_s={warm.seconds:.2f} cache_hits={warm.cache_hits} "
          f"compiled={warm.compiled}", flush=True)
    with tempfile.TemporaryDirectory(prefix="massgrade-bench-quick-") as tmp:
        workdir = Path(tmp)
        estimate = bench_estimate(workdir)
        replay = bench_replay(workdir)
        loops = [bench_loop(n, args.loop_steps, workdir / f"loop{n}") for n in (48, 1000)]
    imm = next(r for r in run_benchmark(sizes=(1000,), kinds=["imm_ckf"], verbose=False) if "estimator" in r)
    print(f"estimate samples_per_s={estimate['samples_per_s']:.3g} variants={estimate['variants']}")
    print(f"replay truck_steps_per_s={replay['replay']:.3g} live_truck_steps_per_s={replay['live']:.3g} "
          f"speedup={replay['speedup']:.3g}")
    for r in loops:
        print(f"N={r['N']} bare={r['bare']:.0f} full={r['full']:.0f} ratio={r['ratio']:.2f}")
    print(f"estimator=imm_ckf N=1000 truck_steps_per_s={imm['truck_steps_per_s']:.3g} reference={imm['reference']:.3g} "
          f"speedup={imm['speedup']:.3g}", flush=True)
    if args.analysis:
        with tempfile.TemporaryDirectory(prefix="massgrade-bench-analysis-") as tmp:
            print(analysis_line(bench_analysis(Path(tmp))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
