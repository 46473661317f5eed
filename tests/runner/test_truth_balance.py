"""The body-frame longitudinal balance: one set of terms in plant, sensors and features, closed on a real run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from analysis.rundir import read_steps, read_trucks
from estimators.features import FrameFeatures
from estimators.frame import FLAGS, SIGNALS, Frame, VehicleParams
from estimators.vehicle_dynamics import GRAVITY, rotating_mass, specific_force
from runner.execute.run import run_experiment
from runner.experiment.schema import parse_experiment
from runner.truck.lateral import LateralModel
from runner.truck.plant import TruckPlant
from runner.truck.vehicle import nominal_vehicle
from sumo_net.trucks import RIGID_6T, TRACTOR_40T, TRUCK_CLASSES

DT = 0.1
#: The HHDDT 65-mph cruise mode's |v̇| statistics (docs/findings/driver_excitation.md) and the bounds
#: the default fleet is held to: share below 0.1 m/s², standard deviation, 95th percentile.
HHDDT_CRUISE = {"share_below_0.1": 0.75, "std_mps2": 0.28, "p95_mps2": 0.45}
DRIVER_BOUNDS = {"share_below_0.1": (0.65, 0.85), "std_mps2": (0.19, 0.37), "p95_mps2": (0.30, 0.59)}


@pytest.fixture(scope="module")
def perfect_run(tmp_path_factory):
    """The default experiment (48 trucks, every route) for 300 s with perfect sensors."""
    directory = tmp_path_factory.mktemp("perfect")
    doc = {"name": "perfect", "run": {"duration_s": 300.0, "report": False}, "sensors": {"preset": "perfect"},
           "estimators": [{"name": "mffrls", "kind": "mffrls"}]}
    run_experiment(parse_experiment(doc, "perfect.toml", directory), directory / "run", progress=False)
    return read_steps(directory / "run"), read_trucks(directory / "run")


def frame_and_vehicle(steps, trucks, true_lever: bool):
    """All recorded rows as one frame, with each row's truck constants (the true l_f when ``true_lever``)."""
    constants = trucks.set_index("truck_id").loc[steps["truck_id"].astype(str)]
    fields = {f: constants[f"vehicle.{f}"].to_numpy(dtype=float) for f in (
        "final_drive", "driveline_efficiency", "wheel_radius_m", "drag_area_m2", "air_density_kgpm3",
        "rolling_resistance", "mass_true_kg", "wheelbase_m", "cog_to_front_axle_m", "cornering_coefficient")}
    if true_lever:
        fields["cog_to_front_axle_m"] = np.array([
            _loaded_lever(TRUCK_CLASSES[c], load) for c, load in zip(constants["truck_class"], constants["load_kg"])])
    frame = Frame(t_s=0.0, dt_s=DT, active=np.ones(len(steps), bool),
                  **{s: steps[f"sensor.{s}"].to_numpy(dtype=float) for s in SIGNALS},
                  **{f: steps[f"sensor.{f}"].to_numpy(dtype=bool) for f in FLAGS})
    return frame, VehicleParams(**fields)


def _loaded_lever(truck, load):
    share = min(load / truck.max_payload_kg, 1.0)
    return truck.cog_to_front_empty_m + share * (truck.cog_to_front_full_m - truck.cog_to_front_empty_m)


@pytest.mark.sumo
def test_plant_truth_closes_the_body_frame_balance_every_step(perfect_run):
    steps, _ = perfect_run
    lhs = steps["true.inertial_mass_kg"] * steps["true.accel_mps2"] - steps["true.yaw_coupling_N"]
    rhs = (steps["true.traction_force_N"] - steps["true.brake_force_N"] - steps["true.cornering_drag_N"]
           - steps["true.aero_drag_N"] - steps["true.rolling_resistance_N"] - steps["true.grade_resistance_N"])
    scale = steps["true.inertial_mass_kg"] * GRAVITY * 0.01 + steps["true.traction_force_N"].abs()
    assert len(steps) > 50_000 and (steps["true.yaw_coupling_N"].abs() > 100).sum() > 1000
    assert ((lhs - rhs).abs() / scale).max() <= 1e-6


@pytest.mark.sumo
def test_frame_and_features_compute_the_plant_terms(perfect_run):
    """With perfect sensors every term computed from the frame by the estimators' features equals the truth's."""
    steps, trucks = perfect_run
    frame, vehicle = frame_and_vehicle(steps, trucks, true_lever=True)
    features = FrameFeatures(frame, vehicle)
    engaged = ~steps["true.shifting"].to_numpy(bool)
    assert engaged.sum() > 50_000
    np.testing.assert_allclose(features.traction_force_N[engaged], steps["true.traction_force_N"][engaged],
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(vehicle.drag_force(frame.wheel_speed_mps), steps["true.aero_drag_N"], rtol=1e-12)
    mass = steps["true.mass_kg"].to_numpy()
    turning = np.abs(steps["true.cornering_drag_N"].to_numpy()) > 1.0
    assert turning.sum() > 1000
    np.testing.assert_allclose((features.cornering_drag_per_mass_mps2 * mass)[turning],
                               steps["true.cornering_drag_N"][turning], rtol=1e-9)
    expected_accel = specific_force(steps["true.accel_mps2"], steps["true.lateral_velocity_mps"],
                                    steps["true.yaw_rate_radps"], steps["true.slope_rad"])
    np.testing.assert_allclose(frame.accel_long_mps2, expected_accel, rtol=0, atol=1e-12)
    balance = (steps["true.inertial_mass_kg"] * steps["true.accel_mps2"] - steps["true.yaw_coupling_N"]
               - features.traction_force_N + steps["true.brake_force_N"] + features.cornering_drag_per_mass_mps2 * mass
               + vehicle.drag_force(frame.wheel_speed_mps) + steps["true.rolling_resistance_N"]
               + steps["true.grade_resistance_N"])
    scale = steps["true.inertial_mass_kg"] * GRAVITY * 0.01 + steps["true.traction_force_N"].abs()
    assert (balance.abs() / scale)[engaged].max() <= 1e-6


@pytest.mark.sumo
def test_default_fleet_acceleration_is_within_bounds_of_the_hhddt_cruise_mode(perfect_run):
    steps, _ = perfect_run
    accel = steps.loc[steps["true.speed_mps"] > 0.5, "true.accel_mps2"].abs()
    measured = {"share_below_0.1": float((accel < 0.1).mean()), "std_mps2": float(steps["true.accel_mps2"].std()),
                "p95_mps2": float(accel.quantile(0.95))}
    for key, (low, high) in DRIVER_BOUNDS.items():
        assert low <= HHDDT_CRUISE[key] <= high
        assert low <= measured[key] <= high, f"{key} = {measured[key]:.3f}, bounds {low}-{high}"


def steady_turn(truck, load, v, radius, grade, exponent=1.0):
    """The plant at constant speed in a steady left turn on a constant grade, after 200 steps."""
    lateral = LateralModel(1, cornering_load_exponent=exponent)
    plant = TruckPlant(1, lateral=lateral)
    slots, active = np.array([0]), np.ones(1, bool)
    plant.assign(slots, [truck], np.array([load]), np.array([v]))
    lateral.assign(slots, [truck], np.array([load]))
    beta = np.full(1, math.atan(grade))
    for k in range(200):
        yaw = lateral.yaw_rate(DT, active, np.full(1, (90.0 - math.degrees(v / radius * DT * k)) % 360.0))
        state, lat = plant.step(DT, active, np.full(1, v), beta, yaw)
    return state, lat, float(beta[0])


@pytest.mark.parametrize("truck, load", [(RIGID_6T, 2500.0), (TRACTOR_40T, 12000.0)])
def test_steady_turn_on_a_grade_matches_the_closed_form(truck, load):
    v, radius, grade = 12.0, 80.0, 0.04
    state, lat, beta = steady_turn(truck, load, v, radius, grade)
    m, r = truck.mass_kg(load), v / radius
    L = truck.wheelbase_m
    l_f = 0.5 * (truck.cog_to_front_empty_m + truck.cog_to_front_full_m)   # half load: the nominal lever
    l_r = L - l_f
    v_y = r * (l_r - v * v / (truck.cornering_coefficient * GRAVITY))      # linear tyres: C = k F_z
    steer = L * r / v + m * v * r / L * (l_r / (truck.cornering_coefficient * m * GRAVITY * l_r / L)
                                        - l_f / (truck.cornering_coefficient * m * GRAVITY * l_f / L))
    drag_c = m * v * r * l_r / L * math.sin(steer)
    aero = 0.5 * truck.drag_area_m2 * truck.air_density_kgpm3 * v * v
    traction = aero + m * GRAVITY * (truck.rolling_resistance * math.cos(beta) + math.sin(beta)) + drag_c - m * v_y * r
    assert state.accel_mps2[0] == pytest.approx(0.0, abs=1e-9)
    assert lat.lateral_velocity_mps[0] == pytest.approx(v_y, rel=1e-9)
    assert lat.steering_angle_rad[0] == pytest.approx(steer, rel=1e-9)
    assert state.cornering_drag_N[0] == pytest.approx(drag_c, rel=1e-9)
    assert state.yaw_coupling_N[0] == pytest.approx(m * v_y * r, rel=1e-9)
    assert state.traction_force_N[0] == pytest.approx(traction, rel=1e-9)
    # the accelerometer's specific force, and the estimators' features with the nominal constants
    assert specific_force(0.0, v_y, r, beta) == pytest.approx(-v_y * r + GRAVITY * math.sin(beta), rel=1e-12)
    vehicle = VehicleParams(**{k: np.array([x]) for k, x in nominal_vehicle(truck, load).items()})
    frame = Frame(t_s=0.0, dt_s=DT, active=np.ones(1, bool), engine_torque_Nm=state.engine_torque_Nm,
                  engine_speed_rpm=state.engine_speed_rpm, gear_ratio=state.gear_ratio,
                  wheel_speed_mps=np.array([v]), accel_long_mps2=np.array([specific_force(0.0, v_y, r, beta)]),
                  yaw_rate_radps=np.array([r]), steering_angle_rad=lat.steering_angle_rad,
                  brake=np.zeros(1, bool), shifting=np.zeros(1, bool))
    features = FrameFeatures(frame, vehicle)
    assert features.yaw_coupling_mps2[0] == pytest.approx(v_y * r, rel=1e-9)
    assert features.cornering_drag_per_mass_mps2[0] * m == pytest.approx(drag_c, rel=1e-9)
    assert features.traction_force_N[0] == pytest.approx(traction, rel=1e-9)


def test_equivalent_mass_of_the_tractor_in_first_and_top_gear():
    """m_eq/m ≥ 1.3 in first gear and ≤ 1.06 in top gear loaded; empty, first gear more than doubles it."""
    t = TRACTOR_40T
    def ratio(load, gear):
        m = t.mass_kg(load)
        m_rot = rotating_mass(gear, t.final_drive, t.driveline_efficiency, t.wheel_radius_m, t.engine_inertia_kgm2,
                              t.gearbox_inertia_kgm2, t.wheel_inertia_kgm2)
        return (m + m_rot) / m
    assert ratio(t.max_payload_kg, t.gear_ratios[0]) >= 1.3
    assert ratio(t.max_payload_kg, t.gear_ratios[-1]) <= 1.06
    assert ratio(0.0, t.gear_ratios[0]) > 2.0
    open_clutch = rotating_mass(t.gear_ratios[0], t.final_drive, t.driveline_efficiency, t.wheel_radius_m,
                                t.engine_inertia_kgm2, t.gearbox_inertia_kgm2, t.wheel_inertia_kgm2, False)
    assert open_clutch == pytest.approx(t.wheel_inertia_kgm2 / t.wheel_radius_m**2)


def accelerate_in_gear(truck, load, gear_index, v, accel):
    """Net force F_t − resistances the plant needs to accelerate at ``accel`` from ``v`` in ``gear_index``."""
    plant = TruckPlant(1)
    plant.assign(np.array([0]), [truck], np.array([load]), np.array([v]))
    plant.gear_index_[0] = gear_index
    plant.since_shift_s_[0] = 0.0   # no shift may start this step
    state = plant.step(DT, np.ones(1, bool), np.array([v + accel * DT]), np.zeros(1))[0]
    assert state.gear[0] == gear_index + 1 and not state.shifting[0]
    assert state.accel_mps2[0] == pytest.approx(accel, rel=1e-9)
    return float(state.traction_force_N[0] - state.aero_drag_N[0] - state.rolling_resistance_N[0]), state


def test_the_same_acceleration_needs_m_eq_times_the_force_in_each_gear():
    t, load, accel = TRACTOR_40T, 24000.0, 0.1
    first, s1 = accelerate_in_gear(t, load, 0, 1.5, accel)
    top, s12 = accelerate_in_gear(t, load, len(t.gear_ratios) - 1, 18.0, accel)
    assert first / top == pytest.approx(s1.inertial_mass_kg[0] / s12.inertial_mass_kg[0], rel=1e-9)
    assert first / top > 1.4


def test_negative_inertia_is_refused_naming_the_class_and_field():
    bad = dataclasses.replace(RIGID_6T, name="odd", engine_inertia_kgm2=-1.0)
    with pytest.raises(ValueError, match=r"odd.*engine_inertia_kgm2.*-1\.0"):
        TruckPlant(1).assign(np.array([0]), [bad], np.zeros(1), np.zeros(1))
