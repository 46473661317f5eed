"""``make bench``: truck-steps per second of the estimators and of the whole loop.

Two parts, in one process so the numbers share the machine's state:

1. every estimator at N = 1, 100, 1000, 10000 against its per-truck reference
   (:func:`runner.bench.estimators.run_benchmark`);
2. the fleet loop at N = 100, 1000, 2000 trucks on the road: (a) *bare* —
   ``simulationStep`` plus the per-truck reads of :class:`runner.sim.sumo_io.FleetReader`
   — and (b) *full* — the same plus plant, speed bounds back to SUMO, lateral
   model, sensors, faults, every estimator kind once (paper parameters) and
   parquet recording — on
   the same simulation, one after the other.

The default network holds about 450 trucks at once, so the loop benchmark runs
on a network of independent copies of the default ``rolling`` loop road (7 km
each, about 80 trucks per copy), built with sumo_net like every scenario.  The
trucks are inserted by bare stepping before anything is timed.  The output
ends with one line per N::

    N=1000 bare=… full=… ratio=…

(truck-steps per second, each the best of three timed windows of the phase;
ratio = full / bare).  The machine is noisy: compare ratios, not absolute
rates, between runs.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
import tomllib
from importlib import resources
from pathlib import Path

import libsumo

from estimators.bank import default_variants
from runner.bench.estimators import run_benchmark
from runner.experiment.schema import load_experiment
from runner.sim.loop import FleetLoop
from runner.sim.slots import SlotTable
from runner.sim.sumo_io import FleetReader, close_simulation, start_simulation
from sumo_net.fleet import read_fleet
from sumo_net.fleet_spec import FleetSpec
from sumo_net.scenario import build_scenario
from sumo_net.spec import NetworkSpec

#: Trucks per copy of the loop road (7 km: about 90 m apart).
TRUCKS_PER_LOOP = 80
#: Timed windows per phase; the fastest counts.
WINDOWS = 3


def bench_network(n_loops: int) -> NetworkSpec:
    """``n_loops`` side-by-side copies of the default network's ``rolling`` loop road."""
    default = tomllib.loads(resources.files("sumo_net.specs").joinpath("default.toml").read_text())
    loop = next(road for road in default["roads"] if road["id"] == "loop")
    document = {
        **{key: value for key, value in default.items() if key not in ("nodes", "roads", "routes")},
        "name": f"bench{n_loops}",
        "nodes": [
            {"id": f"hub{k}", "x_m": 0.0, "y_m": 3000.0 * k, "z_m": 200.0, "heading_deg": 0.0}
            for k in range(n_loops)
        ],
        "roads": [{**loop, "id": f"loop{k}", "from": f"hub{k}", "to": f"hub{k}"} for k in range(n_loops)],
        "routes": [
            {"id": f"rolling{k}", "class": "rolling", "roads": [f"loop{k}"], "loop": True} for k in range(n_loops)
        ],
    }
    return NetworkSpec.from_dict(document, "<bench network>")


def _fill(n_trucks: int, step_s: float, max_steps: int = 20000) -> None:
    """Bare-step until ``n_trucks`` are on the road (nothing timed)."""
    for _ in range(max_steps):
        if libsumo.vehicle.getIDCount() >= n_trucks:
            return
        libsumo.simulationStep()
    raise RuntimeError(f"only {libsumo.vehicle.getIDCount()} of {n_trucks} trucks entered the bench network")


def _best_rate(step, n_steps: int, windows: int = WINDOWS) -> float:
    """Truck-steps per second of ``step(i) -> trucks stepped``: the best of ``windows`` equal windows.

    The best window, not the mean, because on a shared machine noise only ever
    slows a window down.
    """
    per_window = max(1, n_steps // windows)
    rates, step_index = [], 0
    for _ in range(windows):
        t0, trucks = time.perf_counter(), 0
        for _ in range(per_window):
            trucks += step(step_index)
            step_index += 1
        rates.append(trucks / (time.perf_counter() - t0))
    return max(rates)


def bench_loop(n_trucks: int, n_steps: int, workdir: Path) -> dict:
    """Bare and full truck-steps per second with ``n_trucks`` on the road."""
    experiment = load_experiment(None)
    fleet_spec = FleetSpec.validate({"n_trucks": n_trucks, "depart_spacing_s": 2.5, "loop_repeats": 100})
    experiment = dataclasses.replace(
        experiment,
        estimators=default_variants(),
        network=bench_network(math.ceil(n_trucks / TRUCKS_PER_LOOP)),
        fleet=fleet_spec,
        run=dataclasses.replace(experiment.run, duration_s=n_steps * experiment.run.step_s),
    )
    scenario = build_scenario(experiment.network, fleet_spec, experiment.seed, workdir / "scenario")
    fleet = read_fleet(scenario.route_file)
    step_s = experiment.run.step_s
    start_simulation(scenario.sumocfg_file, step_s, experiment.seed)
    try:
        _fill(n_trucks, step_s)
        slots = SlotTable(len(fleet))
        reader = FleetReader(slots)
        slots.admit(list(libsumo.vehicle.getIDList()))

        def bare_step(_step: int) -> int:
            libsumo.simulationStep()
            slots.release(libsumo.simulation.getArrivedIDList())
            slots.admit(list(libsumo.simulation.getDepartedIDList()))
            reader.read()
            return len(slots)

        bare = _best_rate(bare_step, n_steps)
        loop = FleetLoop(experiment, fleet, workdir / "run")
        loop.admit(list(libsumo.vehicle.getIDList()))

        def full_step(step: int) -> int:
            loop.step(step)
            return len(loop.slots)

        full = _best_rate(full_step, n_steps)
        loop.recorder.close()
    finally:
        close_simulation()
    return {"N": n_trucks, "bare": bare, "full": full, "ratio": full / bare}


def main(argv: list[str] | None = None) -> int:
    """Run both benchmarks and print one line per estimator, then one per N."""
    parser = argparse.ArgumentParser(prog="python -m runner.bench.loop", description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 2000], help="trucks on the road")
    parser.add_argument("--steps", type=int, default=300, help="timed steps per phase")
    parser.add_argument("--skip-estimators", action="store_true", help="only the loop benchmark")
    args = parser.parse_args(argv)
    if not args.skip_estimators:
        print("== estimators: truck-steps/s against the per-truck reference ==", flush=True)
        run_benchmark()
    print("\n== fleet loop: truck-steps/s, bare libsumo step + reads vs the full loop ==", flush=True)
    results = []
    for n in args.sizes:
        with tempfile.TemporaryDirectory(prefix=f"massgrade-bench-{n}-") as tmp:
            results.append(bench_loop(n, args.steps, Path(tmp)))
        r = results[-1]
        print(f"  measured N={n}: bare {r['bare']:,.0f}, full {r['full']:,.0f} truck-steps/s", flush=True)
    for r in results:
        print(f"N={r['N']} bare={r['bare']:.0f} full={r['full']:.0f} ratio={r['ratio']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
