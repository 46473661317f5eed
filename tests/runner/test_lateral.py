"""Single-track lateral model against closed forms."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from runner.truck.lateral import LateralModel, heading_from_sumo_angle
from estimators.vehicle_dynamics import GRAVITY
from sumo_net.trucks import RIGID_6T, TRACTOR_40T, TruckClass

DT = 0.1


def test_heading_conversion_from_sumo_degrees_clockwise_from_north():
    np.testing.assert_allclose(heading_from_sumo_angle(np.array([0.0, 90.0, 180.0, 270.0])),
                               [math.pi / 2, 0.0, -math.pi / 2, -math.pi])


def circle_angles(v, radius, steps, start_deg, left=True):
    """SUMO angles of a truck driving a circle: a left turn decreases SUMO's clockwise angle."""
    sign = -1.0 if left else 1.0
    return [(start_deg + sign * math.degrees(v / radius * DT * k)) % 360.0 for k in range(steps)]


def run_circle(truck: TruckClass, load: float, v: float, radius: float, left=True, exponent=0.8):
    model = LateralModel(1, cornering_load_exponent=exponent)
    model.assign(np.array([0]), [truck], np.array([load]))
    return [lateral_step(model, 1, v, a) for a in circle_angles(v, radius, 40, 350.0, left)]


def lateral_step(model: LateralModel, n: int, speed, angle_deg, accel=0.0):
    """One step of the model: the yaw rate from the heading change, then the state at ``speed``."""
    active = np.ones(n, bool)
    yaw_rate = model.yaw_rate(DT, active, np.broadcast_to(np.asarray(angle_deg, float), (n,)))
    return model.state(active, np.broadcast_to(np.asarray(speed, float), (n,)), yaw_rate,
                       np.broadcast_to(np.asarray(accel, float), (n,)))


def test_yaw_rate_is_the_heading_rate_and_zero_on_the_first_step_across_north():
    states = run_circle(RIGID_6T, 0.0, 12.0, 60.0, left=False)  # crosses 0°/360°
    assert states[0].yaw_rate_radps[0] == 0.0
    np.testing.assert_allclose([s.yaw_rate_radps[0] for s in states[1:]], -12.0 / 60.0, rtol=1e-9)
    left = run_circle(RIGID_6T, 0.0, 12.0, 60.0, left=True)
    np.testing.assert_allclose([s.yaw_rate_radps[0] for s in left[1:]], 12.0 / 60.0, rtol=1e-9)


def axle_stiffness(truck: TruckClass, load: float, exponent: float):
    """C_f, C_r = k·F_z0·(F_z/F_z0)^e with F_z0 the empty truck's static axle loads."""
    share = load / truck.max_payload_kg
    l_f = truck.cog_to_front_empty_m + share * (truck.cog_to_front_full_m - truck.cog_to_front_empty_m)
    L = truck.wheelbase_m
    m = truck.mass_kg(load)
    fz = np.array([m * GRAVITY * (L - l_f) / L, m * GRAVITY * l_f / L])
    fz0 = truck.curb_mass_kg * GRAVITY * np.array([(L - truck.cog_to_front_empty_m) / L,
                                                   truck.cog_to_front_empty_m / L])
    return truck.cornering_coefficient * fz0 * (fz / fz0) ** exponent, l_f, m


@pytest.mark.parametrize("truck, load", [(RIGID_6T, 0.0), (RIGID_6T, 5000.0), (TRACTOR_40T, 24000.0)])
def test_steady_state_steering_matches_the_understeer_gradient(truck, load):
    """δ = L/R + K·a_y with K = m/L·(l_r/C_f − l_f/C_r); forces balance a_y and the yaw moment."""
    v, radius = 15.0, 120.0
    s = run_circle(truck, load, v, radius)[-1]
    (c_f, c_r), l_f, m = axle_stiffness(truck, load, 0.8)
    L = truck.wheelbase_m
    l_r = L - l_f
    a_y = v * v / radius
    gradient = m / L * (l_r / c_f - l_f / c_r)
    assert s.steering_angle_rad[0] == pytest.approx(L / radius + gradient * a_y, rel=1e-9)
    assert s.front_lateral_force_N[0] + s.rear_lateral_force_N[0] == pytest.approx(m * a_y, rel=1e-9)
    assert s.front_lateral_force_N[0] * l_f == pytest.approx(s.rear_lateral_force_N[0] * l_r, rel=1e-9)
    assert s.lateral_velocity_mps[0] == pytest.approx(l_r * v / radius - v * s.rear_lateral_force_N[0] / c_r)
    assert s.cornering_drag_N[0] == pytest.approx(s.front_lateral_force_N[0] * math.sin(s.steering_angle_rad[0]))


def test_proportional_cornering_stiffness_is_neutral_steer_at_any_load():
    for load in (0.0, 24000.0):
        s = run_circle(TRACTOR_40T, load, 15.0, 100.0, exponent=1.0)[-1]
        assert s.steering_angle_rad[0] == pytest.approx(TRACTOR_40T.wheelbase_m / 100.0, rel=1e-9)


def test_load_moves_the_centre_of_mass_back_and_changes_the_steering_by_the_gradient():
    """With degressive stiffness the rear-heavy loaded tractor needs less steering than the empty one
    on the same circle: the difference is (K_full − K_empty)·a_y."""
    v, radius = 18.0, 150.0
    empty = run_circle(TRACTOR_40T, 0.0, v, radius)[-1]
    full = run_circle(TRACTOR_40T, 24000.0, v, radius)[-1]
    assert full.rear_axle_load_N[0] / full.front_axle_load_N[0] > empty.rear_axle_load_N[0] / empty.front_axle_load_N[0]
    gradients = []
    for load in (0.0, 24000.0):
        (c_f, c_r), l_f, m = axle_stiffness(TRACTOR_40T, load, 0.8)
        gradients.append(m / TRACTOR_40T.wheelbase_m * ((TRACTOR_40T.wheelbase_m - l_f) / c_f - l_f / c_r))
    difference = full.steering_angle_rad[0] - empty.steering_angle_rad[0]
    assert abs(difference) > 1e-3
    assert difference == pytest.approx((gradients[1] - gradients[0]) * v * v / radius, rel=1e-9)


def test_acceleration_transfers_load_to_the_rear_axle():
    model = LateralModel(2)
    model.assign(np.arange(2), [RIGID_6T, RIGID_6T], np.array([3000.0, 3000.0]))
    s = lateral_step(model, 2, 10.0, 0.0, np.array([0.0, 1.5]))
    m = RIGID_6T.mass_kg(3000.0)
    shift = m * 1.5 * RIGID_6T.cog_height_m / RIGID_6T.wheelbase_m
    assert s.front_axle_load_N[0] - s.front_axle_load_N[1] == pytest.approx(shift)
    assert s.rear_axle_load_N[1] - s.rear_axle_load_N[0] == pytest.approx(shift)
    assert s.front_axle_load_N[0] + s.rear_axle_load_N[0] == pytest.approx(m * GRAVITY)


def test_inactive_slot_keeps_its_heading_and_reassign_restarts_it():
    model = LateralModel(2)
    model.assign(np.arange(2), [RIGID_6T, RIGID_6T], np.zeros(2))
    lateral_step(model, 2, 10.0, np.array([10.0, 20.0]))
    active = np.array([True, False])
    yaw_rate = model.yaw_rate(DT, active, np.array([11.0, 50.0]))
    s = model.state(active, np.full(2, 10.0), yaw_rate, np.zeros(2))
    assert np.isnan(s.yaw_rate_radps[1]) and model.heading_rad_[1] == pytest.approx(heading_from_sumo_angle(20.0))
    model.assign(np.array([0]), [TRACTOR_40T], np.zeros(1))
    s = lateral_step(model, 2, 10.0, np.array([30.0, 21.0]))
    assert s.yaw_rate_radps[0] == 0.0
    assert s.yaw_rate_radps[1] == pytest.approx(-math.radians(1.0) / DT)


def test_invalid_exponent_is_rejected():
    with pytest.raises(ValueError, match="cornering_load_exponent"):
        LateralModel(1, cornering_load_exponent=1.5)
    assert dataclasses.is_dataclass(RIGID_6T)
