"""Physics of the truck plant against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimators.vehicle_dynamics import GRAVITY
from runner.truck.plant import TruckPlant
from sumo_net.trucks import RIGID_6T, TRACTOR_40T, TruckClass

DT = 0.1


def resistance(truck: TruckClass, load_kg: float, slope_rad: float, v: float) -> float:
    """m·g·(sin β + f·cos β) + ½·C_d·A·ρ·v², from the class fields directly (v: the end-of-step speed)."""
    m = truck.mass_kg(load_kg)
    return (m * GRAVITY * (math.sin(slope_rad) + truck.rolling_resistance * math.cos(slope_rad))
            + 0.5 * truck.drag_area_m2 * truck.air_density_kgpm3 * v * v)


def make_plant(trucks, loads, speeds):
    plant = TruckPlant(len(trucks))
    plant.assign(np.arange(len(trucks)), list(trucks), np.array(loads, float), np.array(speeds, float))
    return plant


def drive(plant, steps, wish, slope, active=None):
    """Run ``steps`` steps; ``wish(plant) -> speed wish``; returns the list of states."""
    active = np.ones(plant.n_slots, dtype=bool) if active is None else active
    slope = np.broadcast_to(np.asarray(slope, float), (plant.n_slots,))
    return [plant.step(DT, active, wish(plant), slope)[0] for _ in range(steps)]


@pytest.mark.parametrize("truck, load, grade, v", [
    (RIGID_6T, 5000.0, 0.03, 15.0),
    (RIGID_6T, 0.0, 0.0, 22.0),
    (TRACTOR_40T, 24000.0, 0.02, 20.0),
    (TRACTOR_40T, 10000.0, 0.05, 12.0),
])
def test_constant_speed_traction_equals_resistances(truck, load, grade, v):
    beta = math.atan(grade)
    plant = make_plant([truck], [load], [v])
    states = drive(plant, 50, lambda p: np.full(1, v), beta)
    last = states[-1]
    assert last.speed_mps[0] == pytest.approx(v, abs=1e-9)
    assert not last.shifting[0] and not last.brake[0]
    assert last.traction_force_N[0] == pytest.approx(resistance(truck, load, beta, v), rel=5e-3)
    # and the force is the engine's: F = T·i_g·i_0·η / r_e
    assert last.traction_force_N[0] == pytest.approx(
        last.engine_torque_Nm[0] * last.gear_ratio[0] * truck.final_drive * truck.driveline_efficiency
        / truck.wheel_radius_m, rel=1e-12)


def test_constant_speed_downhill_net_wheel_force_is_negative_resistance():
    beta = math.atan(-0.06)
    plant = make_plant([TRACTOR_40T], [24000.0], [20.0])
    last = drive(plant, 50, lambda p: np.full(1, 20.0), beta)[-1]
    net = last.traction_force_N[0] - last.brake_force_N[0]
    assert net == pytest.approx(resistance(TRACTOR_40T, 24000.0, beta, 20.0), rel=5e-3)
    assert last.engine_torque_Nm[0] == pytest.approx(-TRACTOR_40T.engine_drag_torque_Nm)
    assert last.brake[0] and last.brake_force_N[0] > 0


def climbing_speed_with_drag(truck: TruckClass, load: float, beta: float) -> float:
    """Root of η·P = v·(m g (sin β + f cos β) + ½ C_d A ρ v²)."""
    m = truck.mass_kg(load)
    a = 0.5 * truck.drag_area_m2 * truck.air_density_kgpm3
    b = m * GRAVITY * (math.sin(beta) + truck.rolling_resistance * math.cos(beta))
    roots = np.roots([a, 0.0, b, -truck.driveline_efficiency * truck.engine_max_power_W])
    return float(max(r.real for r in roots if abs(r.imag) < 1e-9))


#: A truck that is power-limited at every engine speed above idle (flat, very high torque curve).
POWER_LIMITED = dataclasses.replace(TRACTOR_40T, name="power_limited",
                                    engine_torque_curve=((500.0, 6000.0), (2100.0, 6000.0)))


@pytest.mark.parametrize("truck, tolerance_with_drag", [(POWER_LIMITED, 5e-3), (TRACTOR_40T, 5e-2)])
def test_power_limited_climbing_speed_on_7_percent(truck, tolerance_with_drag):
    """Wheel power is η·P_max; v* = η·P/(m g (sin β + f cos β)) neglects drag (≈ 1 % here), so
    compare with v* within 5 % and with the exact root including drag within ``tolerance``
    (the real torque curve reaches P_max only between ≈ 1430 and 1900 rpm)."""
    beta = math.atan(0.07)
    load = 24000.0
    plant = make_plant([truck], [load], [22.0])
    states = drive(plant, 1500, lambda p: np.full(1, 22.0), beta)
    v_end = states[-1].speed_mps[0]
    m = truck.mass_kg(load)
    v_star = truck.driveline_efficiency * truck.engine_max_power_W / (
        m * GRAVITY * (math.sin(beta) + truck.rolling_resistance * math.cos(beta)))
    assert v_end == pytest.approx(v_star, rel=0.05)
    assert v_end == pytest.approx(climbing_speed_with_drag(truck, load, beta), rel=tolerance_with_drag)
    assert abs(states[-1].accel_mps2[0]) < 1e-3


def test_loaded_40t_truck_really_slows_on_7_percent_but_empty_one_less():
    beta = math.atan(0.07)
    plant = make_plant([TRACTOR_40T, TRACTOR_40T], [24000.0, 0.0], [22.0, 22.0])
    states = drive(plant, 1200, lambda p: np.full(2, 22.0), beta)
    loaded, empty = states[-1].speed_mps
    assert loaded < 11.0, "a 40 t truck cannot hold 80 km/h up 7 %"
    assert empty > 1.8 * loaded


def accelerate_with_shifts():
    """A loaded 40 t tractor asked for 1 m/s² from standstill to 22 m/s on 1 %."""
    plant = make_plant([TRACTOR_40T], [24000.0], [0.0])
    return drive(plant, 900, lambda p: np.minimum(p.speed_mps_ + 1.0 * DT, 22.0), math.atan(0.01))


def test_a_shift_shows_as_a_dip_in_acceleration():
    states = accelerate_with_shifts()
    accel = np.array([s.accel_mps2[0] for s in states])
    shifting = np.array([s.shifting[0] for s in states])
    traction = np.array([s.traction_force_N[0] for s in states])
    starts = np.flatnonzero(shifting[1:] & ~shifting[:-1]) + 1
    assert len(starts) >= 8
    for k in starts:
        assert traction[k] == 0.0
        assert accel[k] < 0.0 < accel[k - 1], f"no dip at step {k}"
    # traction is interrupted for exactly the shift duration
    runs = np.diff(np.flatnonzero(np.diff(np.r_[0, shifting.astype(int), 0])))[::2]
    assert np.all(runs == round(TRACTOR_40T.shift_duration_s / DT))


def test_shifts_are_never_closer_than_the_minimum_interval():
    """A mixed fleet on a drive cycle with launches, braking and grade changes."""
    rng = np.random.default_rng(3)
    n = 40
    trucks = [RIGID_6T if i % 2 else TRACTOR_40T for i in range(n)]
    loads = rng.uniform(0.0, 1.0, n) * np.array([t.max_payload_kg for t in trucks])
    plant = make_plant(trucks, loads, rng.uniform(0.0, 20.0, n))
    active = np.ones(n, dtype=bool)
    targets = rng.uniform(0.0, 25.0, (6, n))
    grades = rng.uniform(-0.07, 0.07, (6, n))
    gear_prev = plant.gear_index_.copy()
    last_shift = np.full(n, -np.inf)
    gaps = []
    for k in range(3000):
        phase = k // 500
        wish = np.clip(targets[phase], plant.speed_mps_ - 3.0 * DT, plant.speed_mps_ + 1.0 * DT)
        state = plant.step(DT, active, wish, np.arctan(grades[phase]))[0]
        changed = (state.gear - 1) != gear_prev
        t = k * DT
        gaps.extend(t - last_shift[changed])
        last_shift[changed] = t
        assert np.all(np.abs(state.gear - 1 - gear_prev) <= 1)
        gear_prev = state.gear - 1
    gaps = np.array(gaps)
    assert len(gaps) > 5 * n
    assert gaps.min() >= 2.0 - 1e-9


def test_engine_stays_within_full_load_curve_power_and_governed_speed():
    states = accelerate_with_shifts()
    curve = np.array(TRACTOR_40T.engine_torque_curve)
    for s in states:
        rpm, torque = s.engine_speed_rpm[0], s.engine_torque_Nm[0]
        assert TRACTOR_40T.engine_idle_rpm <= rpm <= TRACTOR_40T.engine_max_rpm + 1e-6
        assert torque <= np.interp(rpm, curve[:, 0], curve[:, 1]) + 1e-6
        assert torque * rpm * 2 * math.pi / 60 <= TRACTOR_40T.engine_max_power_W * (1 + 1e-9)


def test_braking_follows_the_request_up_to_the_brake_limit():
    plant = make_plant([RIGID_6T, RIGID_6T], [2000.0, 2000.0], [20.0, 20.0])
    state = plant.step(DT, np.ones(2, bool), np.array([20.0 - 2.0 * DT, 20.0 - 9.0 * DT]), np.zeros(2))[0]
    assert state.accel_mps2[0] == pytest.approx(-2.0)
    assert state.brake.all()
    m = RIGID_6T.mass_kg(2000.0)
    m_eq = state.inertial_mass_kg[1]
    assert m_eq > m
    # backward Euler at the brake limit: m_eq (v1 − v0)/Δt = −(F_b,max + F_drag,engine + m g f + k v1²), v1 > 0
    engine_drag = (RIGID_6T.engine_drag_torque_Nm * state.gear_ratio[1] * RIGID_6T.final_drive
                   * RIGID_6T.driveline_efficiency / RIGID_6T.wheel_radius_m)
    k = 0.5 * RIGID_6T.drag_area_m2 * RIGID_6T.air_density_kgpm3
    constant = RIGID_6T.max_brake_decel_mps2 * m + engine_drag + m * GRAVITY * RIGID_6T.rolling_resistance
    v1 = max(np.roots([k, m_eq / DT, constant - m_eq * 20.0 / DT]).real)
    assert state.speed_mps[1] == pytest.approx(v1, rel=1e-9)
    assert state.brake_force_N[1] == pytest.approx(RIGID_6T.max_brake_decel_mps2 * m, rel=1e-12)


def test_standstill_on_a_grade_is_held_without_rolling_back():
    plant = make_plant([TRACTOR_40T], [24000.0], [0.0])
    states = drive(plant, 30, lambda p: np.zeros(1), math.atan(0.08))
    assert all(s.speed_mps[0] == 0.0 and s.brake[0] and s.engine_torque_Nm[0] == 0.0 for s in states)
    m = TRACTOR_40T.mass_kg(24000.0)
    assert states[-1].brake_force_N[0] == pytest.approx(-m * GRAVITY * math.sin(math.atan(0.08)))


def test_launch_from_standstill_slips_the_clutch_at_idle():
    state = make_plant([RIGID_6T], [5000.0], [0.0]).step(DT, np.ones(1, bool), np.full(1, 0.1), np.zeros(1))[0]
    assert state.gear[0] == 1
    assert state.engine_speed_rpm[0] == RIGID_6T.engine_idle_rpm
    assert state.speed_mps[0] == pytest.approx(0.1)


def test_fleet_slots_are_independent_and_inactive_slots_untouched():
    trucks, loads, speeds = [RIGID_6T, TRACTOR_40T, TRACTOR_40T], [1000.0, 20000.0, 5000.0], [5.0, 15.0, 25.0]
    fleet = make_plant(trucks, loads, speeds)
    active = np.array([True, False, True])
    wish = lambda p: p.speed_mps_ + 0.05  # noqa: E731
    fleet_states = drive(fleet, 200, wish, 0.03, active)
    assert fleet.speed_mps_[1] == 15.0 and np.isnan(fleet_states[-1].speed_mps[1])
    for slot in (0, 2):
        alone = make_plant([trucks[slot]], [loads[slot]], [speeds[slot]])
        alone_states = drive(alone, 200, wish, 0.03)
        assert fleet_states[-1].speed_mps[slot] == alone_states[-1].speed_mps[0]
        assert fleet_states[-1].gear[slot] == alone_states[-1].gear[0]


def test_sync_speed_adopts_sumo_and_counts_corrections():
    plant = make_plant([TRACTOR_40T] * 3, [0.0] * 3, [20.0] * 3)
    n = plant.sync_speed(np.array([True, True, False]), np.array([20.0, 3.0, 0.0]))
    assert n == 1
    np.testing.assert_array_equal(plant.speed_mps_, [20.0, 3.0, 20.0])
    rpm = 3.0 * TRACTOR_40T.final_drive / TRACTOR_40T.wheel_radius_m * 60 / (2 * math.pi)
    gear = plant.gear_index_[1]
    assert rpm * TRACTOR_40T.gear_ratios[gear] <= TRACTOR_40T.shift_up_rpm
    assert gear == 0 or rpm * TRACTOR_40T.gear_ratios[gear - 1] > TRACTOR_40T.shift_up_rpm


def test_bad_truck_class_is_rejected_with_its_name():
    bad = dataclasses.replace(RIGID_6T, name="bad", engine_torque_curve=((1000.0, 500.0), (900.0, 600.0)))
    with pytest.raises(ValueError, match="bad.*engine_torque_curve"):
        make_plant([bad], [0.0], [0.0])
    with pytest.raises(ValueError, match="load_kg"):
        make_plant([RIGID_6T], [-5.0], [0.0])
