"""Whole-trip sensor and fault synthesis (read_rows, apply_rows) equals the step-by-step one bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np

from estimators.frame import FLAGS, SIGNALS
from runner.truck.faults import FaultInjector, FaultSpec
from runner.truck.lateral import LateralState
from runner.truck.plant import PlantState
from runner.truck.sensor_config import SensorConfig
from runner.truck.sensors import SensorSuite
from sumo_net.trucks import RIGID_6T, TRACTOR_40T

DT, N_STEPS, SEED = 0.1, 300, 5
#: (truck id, class, trip, slot, first step, last step + 1): slot 0 is reused by a second trip after a gap.
TRIPS = (("truck_a", RIGID_6T, 0, 0, 0, 150), ("truck_b", TRACTOR_40T, 0, 1, 20, 300),
         ("truck_a", RIGID_6T, 1, 0, 160, 300))
CONFIG = dataclasses.replace(SensorConfig(), torque_latency_s=0.25, gnss=True, lateral_accelerometer=True,
                             gnss_altitude_jump_rate_per_h=3000.0)
FAULTS = [
    FaultSpec(kind="outlier", signal="engine_torque_Nm", times_s=(2.0, 5.0), magnitude=900.0),
    FaultSpec(kind="burst", signal="accel_long_mps2", times_s=(1.0,), duration_s=3.0, sigma=0.4),
    FaultSpec(kind="stuck", signal="wheel_speed_mps", times_s=(0.0, 6.0), duration_s=1.5),
    FaultSpec(kind="dropout", signal="accel_long_mps2", rate_per_h=900.0, duration_s=0.7, name="rate_dropout"),
    FaultSpec(kind="stuck", signal="engine_speed_rpm", rate_per_h=700.0, duration_s=1.0, share=0.6),
]


def _truth(rng: np.random.Generator, n: int) -> tuple[PlantState, LateralState, np.ndarray, np.ndarray]:
    """Random truth of ``n`` rows: every plant and lateral field, slope and altitude."""
    def field_values(f):
        if f.name in ("shifting", "brake"):
            return rng.random(n) < 0.1
        if f.name == "gear":
            return rng.integers(1, 12, n).astype(np.int8)
        return rng.normal(10.0, 5.0, n)
    plant = PlantState(**{f.name: field_values(f) for f in dataclasses.fields(PlantState)})
    lateral = LateralState(**{f.name: rng.normal(0.0, 0.1, n) for f in dataclasses.fields(LateralState)})
    return plant, lateral, rng.normal(0.0, 0.03, n), rng.normal(300.0, 20.0, n)


def _rows_of(cls, state, rows: np.ndarray):
    """The ``rows`` of a PlantState or LateralState."""
    return cls(**{f.name: getattr(state, f.name)[rows] for f in dataclasses.fields(cls)})


def _stepped(truth) -> list[dict[str, np.ndarray]]:
    """Per trip, its signals read step by step over the slot axis, trips entering slots as the runner admits."""
    plant, lateral, slope, altitude = truth
    sensors, faults = SensorSuite(2, CONFIG, SEED), FaultInjector(FAULTS, 2, SEED)
    out = [{name: [] for name in SIGNALS + FLAGS} for _ in TRIPS]
    for k in range(N_STEPS):
        active = np.zeros(2, dtype=bool)
        for truck, cls, trip, slot, first, end in TRIPS:
            if k == first:
                sensors.assign(np.array([slot]), [truck], [cls], [trip])
                faults.assign(np.array([slot]), [truck])
            active[slot] |= first <= k < end
        rows = k * 2 + np.arange(2)  # the truth of step k, slot s is row 2k + s
        frame = sensors.read(k * DT, DT, active, _rows_of(PlantState, plant, rows),
                             _rows_of(LateralState, lateral, rows), slope[rows], altitude[rows])
        faults.apply(k * DT, frame)
        for i, (_, _, _, slot, first, end) in enumerate(TRIPS):
            if first <= k < end:
                for name in SIGNALS + FLAGS:
                    out[i][name].append(getattr(frame, name)[slot])
    return [{name: np.array(values) for name, values in trip.items()} for trip in out]


def test_whole_trip_reading_equals_step_by_step():
    truth = _truth(np.random.default_rng(2), 2 * N_STEPS)
    stepped = _stepped(truth)
    rows = np.concatenate([2 * np.arange(first, end) + slot for _, _, _, slot, first, end in TRIPS])
    trip_of_row = np.repeat(np.arange(len(TRIPS)), [end - first for *_, first, end in TRIPS])
    sample = np.concatenate([np.arange(end - first) for *_, first, end in TRIPS]).astype(np.uint64)
    plant, lateral, slope, altitude = truth
    sensors, faults = SensorSuite(len(TRIPS), CONFIG, SEED), FaultInjector(FAULTS, len(TRIPS), SEED)
    every = np.arange(len(TRIPS))
    sensors.assign(every, [t[0] for t in TRIPS], [t[1] for t in TRIPS], [t[2] for t in TRIPS])
    faults.assign(every, [t[0] for t in TRIPS])
    signals = sensors.read_rows(DT, trip_of_row, sample, _rows_of(PlantState, plant, rows),
                                _rows_of(LateralState, lateral, rows), slope[rows], altitude[rows])
    faults.apply_rows(DT, (rows // 2) * DT, trip_of_row, sample, signals)
    compared = 0
    for i in range(len(TRIPS)):
        for name in SIGNALS + FLAGS:
            mine = signals.get(name, np.full(len(rows), np.nan))[trip_of_row == i]
            assert np.array_equal(mine, stepped[i][name], equal_nan=True), (i, name)
            compared += 1
    assert compared == len(TRIPS) * len(SIGNALS + FLAGS)
    fixes = np.isfinite(signals["gnss_altitude_m"])
    assert 0 < fixes.sum() < len(rows) and np.isnan(signals["accel_long_mps2"]).any()
