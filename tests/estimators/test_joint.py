"""The joint mass-slope-offset EKF: its filterpy twin, conformance, what it recovers, and NaN where unsupported."""

import math
import pickle

import numpy as np
import pytest

from estimators.base import WITHHELD_OUTPUTS
from estimators.frame import VEHICLE_FIELDS
from estimators.joint import CalibratedJointEKF, JointEKF
from estimators.reference.joint_twin import JointTwin
from estimators.registry import create
from estimators.synthetic import coupled_log, paper_truck, synthesize
from estimators.testing import check_estimator

OUTPUTS = ("mass_kg", "mass_var_kg2", "slope_rad", "slope_var_rad2", "offset_mps2", "offset_var_m2ps4")


def _with_driveline(log, pitch: float = 0.004):
    """Give the synthetic trucks rotating inertias and a chassis pitch, so those terms are exercised."""
    n = log.vehicle.n_slots
    log.vehicle.engine_inertia_kgm2 = np.full(n, 3.0)
    log.vehicle.gearbox_inertia_kgm2 = np.full(n, 0.5)
    log.vehicle.wheel_inertia_kgm2 = np.full(n, 60.0)
    log.vehicle.pitch_stiffness_rad_per_mps2 = np.full(n, pitch)
    return log


def _with_dropouts(log):
    sig = log.signals
    sig["wheel_speed_mps"][50:53, 1] = np.nan
    sig["engine_torque_Nm"][80:85, 2] = np.nan          # the kinematic law
    sig["active"][100:110, 3] = False
    sig["brake"][120:135, 0] = True
    sig["shifting"][140:150, 1] = True                   # the shift law
    sig["gear_ratio"][140:150, 1] = np.nan
    sig["accel_long_mps2"][160:170, 2] = np.nan
    sig["engine_torque_Nm"][160:166, 2] = np.nan         # neither: the blind law
    sig["yaw_rate_radps"][200:220, 0] = np.nan           # lateral terms assumed zero
    sig["wheel_speed_mps"][300:305, 3] += 0.5            # a burst the gate rejects
    sig["accel_long_mps2"][::41, 1] += 2.0               # accelerometer outliers
    return log


@pytest.mark.parametrize("params", [{}, {"measurement_noise": (1e-3, 4e-3), "gate": (6.63, 6.63),
                                         "support_ratio": 0.9, "mass_bounds_kg": (5000.0, 9000.0),
                                         "initial_mass_kg": 7000.0}],
                         ids=["default", "tight"])
def test_joint_ekf_equals_filterpy_twin(params):
    log = _with_dropouts(_with_driveline(coupled_log(accel_offset_mps2=0.12)))
    est = create("joint_ekf", **params).bind(log.vehicle)
    twins = [JointTwin(est.get_params(), {f: float(getattr(log.vehicle, f)[i]) for f in VEHICLE_FIELDS})
             for i in range(log.vehicle.n_slots)]
    flags = ("updated", "gated", "lateral_assumed", "mass_withheld", "slope_withheld", "offset_withheld")
    counts = dict.fromkeys((*flags, "finite_mass", "nan_mass"), 0)
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            ref = twin.step(frame, i)
            for name in OUTPUTS:
                assert out[name][i] == pytest.approx(ref[name], rel=1e-7, abs=1e-12, nan_ok=True), (k, i, name)
            for flag in flags:
                assert out[flag][i] == ref[flag], (k, i, flag)
                counts[flag] += ref[flag]
            counts["finite_mass" if math.isfinite(ref["mass_kg"]) else "nan_mass"] += 1
    assert all(n > 0 for n in counts.values()), counts


def test_joint_ekf_conforms():
    assert "pickle_round_trip" in check_estimator(JointEKF)


def test_joint_ekf_recovers_mass_offset_and_slope():
    log = _with_driveline(coupled_log(n=4, duration_s=300.0, accel_offset_mps2=0.15), pitch=0.0)
    # the synthetic truth has no rotating inertia: tell the filter so
    for name in ("engine_inertia_kgm2", "gearbox_inertia_kgm2", "wheel_inertia_kgm2"):
        setattr(log.vehicle, name, np.zeros(log.vehicle.n_slots))
    est = JointEKF().bind(log.vehicle)
    slopes = []
    for frame in log.frames():
        out = est.step(frame)
        slopes.append(out["slope_rad"])
    slope_err = np.asarray(slopes)[-1000:] - log.truth["slope_rad"][-1000:]
    np.testing.assert_allclose(out["mass_kg"], log.vehicle.mass_true_kg, rtol=0.03)
    np.testing.assert_allclose(out["offset_mps2"], 0.15, atol=0.01)
    assert np.all(np.sqrt(out["offset_var_m2ps4"]) < 0.01)  # its own error bound is as tight as the test's
    assert np.sqrt(np.mean(slope_err**2)) < np.deg2rad(0.15)
    assert np.all(np.sqrt(out["mass_var_kg2"]) < 0.03 * out["mass_kg"])


def test_joint_ekf_reports_nan_where_nothing_supports_an_estimate():
    log = coupled_log(n=2, duration_s=60.0)
    log.signals["accel_long_mps2"][:] = np.nan          # CAN only: no offset, ever
    log.signals["engine_torque_Nm"][:, 1] = np.nan      # and truck 1 without torque: no mass, no slope
    est = JointEKF().bind(log.vehicle)
    for frame in log.frames():
        out = est.step(frame)
    assert np.isnan(out["offset_mps2"]).all() and np.isnan(out["offset_var_m2ps4"]).all()
    assert np.isfinite(out["mass_kg"][0]) and np.isfinite(out["slope_rad"][0])
    assert np.isnan(out["mass_kg"][1]) and np.isnan(out["slope_rad"][1])
    for flag, outputs in WITHHELD_OUTPUTS.items():  # the flags mark exactly the withheld estimates
        for output in outputs:
            np.testing.assert_array_equal(out[flag], np.isnan(out[output]), err_msg=output)
    assert out["lateral_assumed"].sum() == 0


@pytest.mark.slow
def test_joint_ekf_covariance_stays_symmetric_positive_definite_through_faults():
    log = _with_dropouts(_with_driveline(coupled_log(n=4, duration_s=600.0, accel_offset_mps2=0.1)))
    rng = np.random.default_rng(3)
    burst = rng.random(log.signals["engine_torque_Nm"].shape) < 0.01
    log.signals["engine_torque_Nm"][burst] += 1500.0
    est = JointEKF().bind(log.vehicle)
    n_checked = 0
    for k, frame in enumerate(log.frames()):
        est.step(frame)
        if k % 50 == 0:
            P = np.moveaxis(est.P_, -1, 0)
            np.testing.assert_allclose(P, np.swapaxes(P, 1, 2), rtol=0, atol=1e-12)
            assert np.linalg.eigvalsh(P).min() > 0
            n_checked += 1
    assert n_checked == 120
    copy = pickle.loads(pickle.dumps(est))
    frame = log.frame(10)
    a, b = est.step(frame), copy.step(frame)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


@pytest.mark.parametrize("name,value", [("process_noise", (1e-2, 1e-4)), ("support_ratio", 0.0),
                                        ("initial_mass_kg", -1.0), ("accel_input_std", 0.0),
                                        ("mass_bounds_kg", (9000.0, 3000.0))])
def test_joint_ekf_rejects_bad_hyperparameters(name, value):
    with pytest.raises(ValueError, match=name):
        JointEKF(**{name: value})



def _trip(masses, gain_error: float, seed: int):
    """One 240 s trip of four 6 t-curb trucks of ``masses``; their CAN torque reads (1 + gain_error) × the truth."""
    vehicle = paper_truck(4, masses)
    vehicle.curb_mass_kg = np.full(4, 6000.0)
    for name in ("engine_inertia_kgm2", "gearbox_inertia_kgm2", "wheel_inertia_kgm2"):
        setattr(vehicle, name, np.zeros(4))          # the synthetic truth has no rotating inertia
    return synthesize(vehicle, 240.0, 0.1, speed=lambda t: 10.0 + 2.0 * np.sin(2 * np.pi * t / 20.0),
                      slope=lambda t: 0.04 * np.sin(2 * np.pi * t / 90.0), curvature=lambda t: 0.0 * t,
                      accel_noise_std=0.02, speed_noise_std=0.003, torque_noise_rel=0.01,
                      torque_gain_bias=gain_error, accel_offset_mps2=0.1, seed=seed)


def _final_masses(est, log):
    for frame in log.frames():
        out = est.step(frame)
    return out["mass_kg"]


@pytest.mark.slow
@pytest.mark.parametrize("gain_error", [0.06, -0.05])
def test_calibration_on_an_empty_trip_removes_the_torque_gain_error(gain_error):
    empty, loaded = _trip(np.full(4, 6000.0), gain_error, 1), _trip([9000.0, 12000.0, 15000.0, 8000.0], gain_error, 2)
    est = create("joint_ekf_calibrated").bind(empty.vehicle)
    plain = create("joint_ekf").bind(empty.vehicle)
    for e in (est, plain):
        _final_masses(e, empty)
        e.start_trip(np.arange(4))
    np.testing.assert_allclose(est.torque_gain_, 1.0 + gain_error, rtol=0.015)
    calibrated, uncalibrated = _final_masses(est, loaded), _final_masses(plain, loaded)
    truth = loaded.vehicle.mass_true_kg
    np.testing.assert_allclose(uncalibrated / truth, 1.0 + gain_error, rtol=0.02)   # the gain enters 1:1
    np.testing.assert_allclose(calibrated, truth, rtol=0.015)


def test_calibration_waits_for_a_trip_that_fits_the_gain_range():
    loaded = _trip([9000.0, 12000.0, 15000.0, 8000.0], 0.05, 3)
    est = create("joint_ekf_calibrated").bind(loaded.vehicle)
    _final_masses(est, loaded)
    est.start_trip(np.array([0, 2]))
    np.testing.assert_array_equal(est.torque_gain_, 1.0)            # no empty trip yet: uncalibrated
    np.testing.assert_allclose(est.gain_ratio_min_[[0, 2]], 1.05 * np.array([1.5, 2.5]), rtol=0.02)
    assert np.isinf(est.gain_ratio_min_[[1, 3]]).all()              # trucks still on their first trip
    est.reset(np.array([0]))                                        # a new truck forgets the calibration
    assert np.isinf(est.gain_ratio_min_[0])


def test_calibrated_joint_ekf_conforms():
    assert "pickle_round_trip" in check_estimator(CalibratedJointEKF)
    with pytest.raises(ValueError, match=r"gain_limit=0\.0"):
        CalibratedJointEKF(gain_limit=0.0)
