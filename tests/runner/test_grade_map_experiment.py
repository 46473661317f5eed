"""The built-in ``grade_map.toml``: ≥ 20 passes of the loop road by several trucks, plus the other routes."""

from __future__ import annotations

from importlib import resources

from runner.experiment.schema import load_experiment
from sumo_net.fleet import draw_fleet
from sumo_net.spec import ROUTE_CLASSES


def test_the_grade_map_experiment_passes_the_loop_20_times_by_several_trucks_and_drives_every_route():
    path = resources.files("runner.experiment.builtin").joinpath("grade_map.toml")
    experiment = load_experiment(str(path))
    fleet = experiment.fleet
    entries = draw_fleet(fleet, list(ROUTE_CLASSES), {r: f"{r}_start" for r in ROUTE_CLASSES}, experiment.seed)
    trucks = {route: {e.truck_id for e in entries if e.route == route} for route in ROUTE_CLASSES}
    assert len(trucks["rolling"]) >= 2
    assert len(trucks["rolling"]) * fleet.loop_repeats >= 20   # first trips alone: 20 passes of every loop segment
    assert all(trucks[route] for route in ROUTE_CLASSES)
    slope = [v for v in experiment.estimators if v.kind in ("imm_ckf", "ckf_kinematic")]
    assert slope and experiment.sensors.accelerometer and not experiment.faults
