"""Trucks driving several trips: one identity and its constants, a new load and per-trip errors each trip."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.rundir import load_summary, read_steps, read_trucks
from estimators.bank import EstimatorBank
from runner.execute.run import run_experiment
from runner.experiment.schema import ExperimentError, parse_experiment
from runner.truck.sensor_config import SensorConfig
from runner.truck.sensors import SensorSuite
from sumo_net.fleet import draw_fleet
from sumo_net.fleet_spec import FleetSpec
from sumo_net.trucks import RIGID_6T, TRACTOR_40T

PER_TRUCK = ("torque_gain_bias_", "wheel_scale_error_", "accel_misalignment_rad_", "steering_offset_rad_")
PER_TRIP = ("accel_bias_mps2_", "yaw_rate_bias_radps_", "lat_accel_bias_mps2_")


def test_sensor_constants_per_truck_stay_and_per_trip_ones_are_drawn_anew():
    config = SensorConfig(lateral_accelerometer=True, gnss=True)
    suite = SensorSuite(3, config, seed=5)
    trucks = [RIGID_6T, TRACTOR_40T, RIGID_6T]
    suite.assign(np.arange(3), ["a", "b", "c"], trucks, [0, 0, 0])
    first = {name: getattr(suite, name).copy() for name in PER_TRUCK + PER_TRIP}
    first_drift = suite.gnss_.drift_m_.copy()
    suite.assign(np.arange(3), ["a", "b", "c"], trucks, [1, 1, 1])
    for name in PER_TRUCK:
        np.testing.assert_array_equal(getattr(suite, name), first[name])
        assert np.all(first[name] != 0.0)
    for name in PER_TRIP:
        assert np.all(getattr(suite, name) != first[name]), name
    assert np.all(suite.gnss_.drift_m_ != first_drift)


def test_later_trips_draw_their_own_loads_and_empty_backhauls():
    spec = FleetSpec.validate({"n_trucks": 40, "trips_per_truck": 3, "empty_trip_share": 0.5})
    entries = draw_fleet(spec, ["r"], {"r": "e0"}, seed=4)
    assert len(entries) == 120
    by_truck = {}
    for e in entries:
        by_truck.setdefault(e.truck_id, {})[e.trip] = e
    assert len(by_truck) == 40 and all(sorted(trips) == [0, 1, 2] for trips in by_truck.values())
    later = [trips[k] for trips in by_truck.values() for k in (1, 2)]
    empty = sum(e.load_kg == 0.0 for e in later)
    assert 25 <= empty <= 55                         # half of 80, binomial
    assert all(trips[k].truck is trips[0].truck for trips in by_truck.values() for k in (1, 2))
    assert len({trips[0].load_kg for trips in by_truck.values()}) == 40
    assert all(np.isnan(e.depart_s) for e in later) and all(e.vehicle_id == f"{e.truck_id}.trip{e.trip}" for e in later)


class CountingBank(EstimatorBank):
    """Records which slots started another trip and which were reset."""

    calls: list = []

    def reset(self, slots):
        CountingBank.calls.append(("reset", tuple(int(s) for s in slots)))
        super().reset(slots)

    def start_trip(self, slots):
        CountingBank.calls.append(("start_trip", tuple(int(s) for s in slots)))
        super().start_trip(slots)


@pytest.fixture(scope="module")
def trips_run(tmp_path_factory):
    """Three 6 t trucks on the coupled road, three trips each, 30 s turnaround (real SUMO)."""
    directory = tmp_path_factory.mktemp("trips")
    doc = {"name": "trips", "run": {"duration_s": 800.0, "report": False},
           "fleet": {"n_trucks": 3, "classes": {"rigid_6t": 1}, "routes": {"coupled": 1}, "trips_per_truck": 3,
                     "turnaround_s": 30.0},
           "estimators": [{"name": "mffrls", "kind": "mffrls"}]}
    experiment = parse_experiment(doc, "trips.toml", directory)
    import runner.sim.loop as loop
    original, CountingBank.calls = loop.EstimatorBank, []
    loop.EstimatorBank = CountingBank
    try:
        run_experiment(experiment, directory / "run", progress=False)
    finally:
        loop.EstimatorBank = original
    return directory / "run", list(CountingBank.calls)


@pytest.mark.sumo
def test_a_truck_keeps_its_slot_and_id_and_each_trip_is_scored(trips_run):
    run_dir, calls = trips_run
    steps = read_steps(run_dir, ["t_s", "truck_id", "trip", "slot", "true.mass_kg"])
    trucks = read_trucks(run_dir)
    assert len(trucks) == 9 and trucks["truck_id"].nunique() == 3
    per_trip = steps.groupby(["truck_id", "trip"], observed=True).agg(slot=("slot", "unique"), t0=("t_s", "min"),
                                                                       t1=("t_s", "max"))
    assert len(per_trip) == 9
    truck_of_row = trucks.set_index("vehicle_id")["truck_id"]
    for truck, group in per_trip.groupby(lambda key: truck_of_row[key[0]]):
        slots = {int(s) for arr in group["slot"] for s in arr}
        assert len(slots) == 1, f"{truck} changed slots: {slots}"
        starts, ends = group["t0"].to_numpy(), group["t1"].to_numpy()
        assert np.all(starts[1:] >= ends[:-1] + 30.0 - 0.2)       # the turnaround between trips
    loads = trucks.pivot(index="truck_id", columns="trip", values="load_kg")
    assert (loads.nunique(axis=1) > 1).all()
    summary = load_summary(run_dir)
    assert sorted(summary["trip"].unique()) == [0, 1, 2] and summary["truck_id"].nunique() == 3
    masses = summary.set_index(["truck_id", "trip"])["mass_true_kg"]
    np.testing.assert_allclose(masses.to_numpy(), trucks.set_index(["truck_id", "trip"]).loc[masses.index,
                                                                                              "mass_true_kg"])
    started = [slot for kind, slots in calls if kind == "start_trip" for slot in slots]
    assert len(started) == 6                       # two later trips for each of three trucks
    resets = [slot for kind, slots in calls if kind == "reset" for slot in slots]
    assert sorted(resets) == [0, 1, 2]


def test_trips_per_truck_must_be_a_positive_integer():
    with pytest.raises(ExperimentError, match=r"t\.toml: \[fleet\]: trips_per_truck = 0 must be a positive integer"):
        parse_experiment({"fleet": {"trips_per_truck": 0}}, "t.toml", None)
    with pytest.raises(ExperimentError, match=r"empty_trip_share = 1\.5"):
        parse_experiment({"fleet": {"empty_trip_share": 1.5}}, "t.toml", None)
