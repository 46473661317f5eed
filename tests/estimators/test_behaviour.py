"""Behaviour on synthetic logs with known truth (no SUMO)."""

import warnings

import numpy as np
import pytest

from estimators.registry import create
from estimators.synthetic import coupled_log, paper_truck, synthesize
from estimators.presets import TUNED_IMM, TUNED_SLOPE



def _run(kind, log, mass=None, **params):
    est = create(kind, **params).bind(log.vehicle)
    return {k: np.array(v) for k, v in zip(est.outputs, zip(*[est.step(f, mass).values() for f in log.frames()]))}


def test_mffrls_beats_ffrls_under_outliers():
    log = coupled_log(n=4, duration_s=200.0, seed=5)
    rng = np.random.default_rng(5)
    spikes = rng.random(log.signals["accel_long_mps2"].shape) < 0.01
    log.signals["accel_long_mps2"][spikes] += rng.choice([-2.0, 2.0], spikes.sum())
    truth = log.vehicle.mass_true_kg
    rmse = {kind: np.sqrt(np.mean((_run(kind, log)["mass_kg"][500:] - truth) ** 2)) for kind in ("ffrls", "mffrls")}
    assert rmse["mffrls"] < 0.5 * rmse["ffrls"], rmse


def test_kinematic_ckf_is_biased_in_turns_by_vy_r_and_the_imm_is_not():
    log = coupled_log(n=4, duration_s=240.0, seed=2, torque_gain_bias=0.04)
    t = np.arange(log.n_steps) * 0.1
    turn = (t % 60.0) >= 30.0
    expected_bias = -np.mean(log.truth["vy_r_mps2"][turn]) / 9.80665
    mass = log.vehicle.mass_true_kg * 1.03
    kin = _run("ckf_kinematic", log)["slope_rad"] - log.truth["slope_rad"]
    imm = _run("imm_ckf", log, mass)["slope_rad"] - log.truth["slope_rad"]
    assert expected_bias < -0.002
    assert abs(kin[turn].mean() - expected_bias) < 0.25 * abs(expected_bias)
    assert abs(imm[turn].mean()) < 0.35 * abs(expected_bias)
    straight = ~turn & (t > 5)
    assert abs(kin[straight].mean()) < 0.1 * abs(expected_bias)


def _realistic_coupled_log(seed):
    """Coupled road with the runner's wheel-speed and accelerometer noise, a 4 % torque gain error."""
    return coupled_log(n=4, duration_s=240.0, seed=seed, torque_gain_bias=0.04, speed_noise_std=0.02,
                       accel_noise_std=0.03, torque_noise_rel=0.015)


@pytest.mark.parametrize("seed", [2, 9])
def test_tuned_imm_removes_the_turn_bias_of_the_kinematic_ckf(seed):
    log = _realistic_coupled_log(seed)
    t = np.arange(log.n_steps) * 0.1
    turn = (t % 60.0) >= 30.0
    straight = ~turn & (t > 10)
    expected_bias = -np.mean(log.truth["vy_r_mps2"][turn]) / 9.80665      # −v_y·r_z / g
    kin = _run("ckf_kinematic", log, **TUNED_SLOPE)
    imm = _run("imm_ckf", log, log.vehicle.mass_true_kg * 1.03, **TUNED_IMM)
    kin_err, imm_err = (o["slope_rad"] - log.truth["slope_rad"] for o in (kin, imm))
    assert expected_bias < -0.003
    assert abs(kin_err[turn].mean() - expected_bias) < 0.3 * abs(expected_bias)
    assert abs(kin_err[straight].mean()) < 0.2 * abs(expected_bias)
    assert abs(imm_err[turn].mean()) < 0.3 * abs(expected_bias)
    assert np.sqrt(np.mean(imm_err[t > 10] ** 2)) < 0.85 * np.sqrt(np.mean(kin_err[t > 10] ** 2))
    # Not asserted: "the IMM weights the kinematic model on straights and the dynamic one in turns".
    # Each model's β absorbs a slowly varying model error, so the innovations -- and the mode
    # probabilities -- hardly see it; the turn bias goes because mixing pulls the kinematic
    # model's β toward the dynamic one (docs/findings/imm_modes.md).


def test_offset_variant_removes_the_mass_bias_of_an_accelerometer_offset():
    """b = 0.04 m/s² at a mean excitation φ̄ ≈ 0.45 m/s²: MFFRLS errs by about −b/φ̄ ≈ −9 %."""
    masses = np.array([6000.0, 9000.0, 11000.0, 20000.0])
    vehicle = paper_truck(4, masses)
    phase = 0.5 * np.arange(4)
    log = synthesize(vehicle, 600.0, 0.1, speed=lambda t: 12.0 + 0.0 * phase,
                     slope=lambda t: 0.035 + 0.03 * np.sin(2 * np.pi * t / 120.0 + phase),
                     curvature=lambda t: 0.0 * t + 0.0 * phase, accel_noise_std=0.03, speed_noise_std=0.02,
                     torque_noise_rel=0.015, accel_offset_mps2=0.04, seed=4)
    phi_mean = np.mean(log.signals["accel_long_mps2"] + vehicle.rolling_resistance * 9.80665)
    plain = _run("mffrls", log)["mass_kg"][-1] / masses - 1.0
    joint = _run("mffrls_offset", log)
    joint_error = joint["mass_kg"][-1] / masses - 1.0
    np.testing.assert_allclose(plain, -0.04 / phi_mean, atol=0.03)
    assert np.all(np.abs(joint_error) < 0.35 * np.abs(plain)), (plain, joint_error)
    np.testing.assert_allclose(joint["offset_mps2"][-1], 0.04, atol=0.015)


def test_rls_mf_converges_to_the_mass_and_tracks_a_grade_step():
    """Vahidi-style joint RLS: fast speed oscillation (period 4-6 s) excites 1/m; the grade steps 2 % -> 6 %."""
    masses = np.array([6000.0, 9000.0, 15000.0, 30000.0])
    phase = 0.7 * np.arange(4)
    log = synthesize(paper_truck(4, masses), 300.0, 0.1,
                     speed=lambda t: 12.0 + phase + np.sin(2 * np.pi * t / (4 + phase)),
                     slope=lambda t: 0.02 + 0.04 * (t >= 150.0) + 0.0 * phase,
                     curvature=lambda t: 0.0 * t + 0.0 * phase,
                     speed_noise_std=0.02, accel_noise_std=0.03, torque_noise_rel=0.015, seed=1)
    out = _run("rls_mf", log)
    t = np.arange(log.n_steps) * 0.1
    mass_error = out["mass_kg"] / masses - 1.0
    assert np.all(np.abs(mass_error[(t > 60) & (t < 150)]) < 0.05), np.abs(mass_error).max()
    assert np.all(np.abs(mass_error[t > 200]) < 0.05)
    slope_error = out["slope_rad"] - log.truth["slope_rad"]
    assert np.sqrt(np.mean(slope_error[(t > 160) & (t < 300)] ** 2)) < 0.005     # tracks the step within 10 s
    assert np.abs(slope_error[(t > 140) & (t < 150)]).mean() < 0.005


@pytest.mark.parametrize("value", [0.0, -0.1, np.pi / 2, np.nan])
def test_rls_mf_refuses_a_slope_bound_outside_zero_to_a_right_angle(value):
    with pytest.raises(ValueError) as err:
        create("rls_mf", slope_bound_rad=value)
    message = str(err.value)
    assert "\n" not in message and ("slope_bound_rad=" in message or "slope_bound_rad = nan" in message), message




@pytest.mark.parametrize("kind", ["ckf_dynamic", "ekf_dynamic", "imm_ckf"])
def test_dynamic_filters_survive_a_negative_mass_estimate_and_empty_slots_without_warnings(kind):
    """A mass source below zero (an unguarded MFFRLS, docs/findings/mass_rls.md) must not make the dynamic
    filters divide by it and overflow: a non-positive mass means "dynamic model undefined" (kinematic
    fallback, like a missing torque)."""
    log = coupled_log(n=6, duration_s=120.0, seed=3)
    vehicle = log.vehicle
    for name in ("final_drive", "wheel_radius_m", "mass_true_kg", "wheelbase_m"):
        getattr(vehicle, name)[4:] = np.nan              # slots 4 and 5 never assigned
    log.signals["active"][:, 4:] = False
    log.signals["wheel_speed_mps"][100:110, 1] = np.nan
    mass = vehicle.mass_true_kg.copy()
    mass[0] = -3000.0
    est = create(kind).bind(vehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        outs = [est.step(frame, mass) for frame in log.frames()]
    slope = np.array([o["slope_rad"] for o in outs])
    assert np.all(np.isfinite(slope[:, :4]))
    assert np.all(np.abs(slope[-300:, 0] - log.truth["slope_rad"][-300:, 0]) < 0.1)   # kinematic fallback


def _flat_cruise_with_offset(offset_mps2):
    """A 23 t truck at constant speed on a flat road: y = m g f ≈ +1.5 kN, φ = g f + b."""
    masses = np.full(3, 23000.0)
    return synthesize(paper_truck(3, masses), 60.0, 0.1, speed=lambda t: 17.7 + 0.0 * masses,
                      slope=lambda t: 0.0 * t + 0.0 * masses, curvature=lambda t: 0.0 * t + 0.0 * masses,
                      accel_noise_std=0.02, torque_noise_rel=0.01, accel_offset_mps2=offset_mps2, seed=7)


@pytest.mark.parametrize("kind", ["ffrls", "mffrls"])
def test_rls_mass_stays_in_its_bounds_when_force_and_excitation_disagree_in_sign(kind):
    """y > 0 while an offset makes φ ≈ −0.14 m/s²: without the projection the estimate leaves every physical mass."""
    log = _flat_cruise_with_offset(-0.2)
    y_phi = log.signals["accel_long_mps2"] + log.vehicle.rolling_resistance * 9.80665
    assert np.mean(y_phi < -0.1) > 0.9                           # the bad regime: |φ| passes the excitation gate
    projected = _run(kind, log)
    assert projected["mass_kg"].min() == 2000.0                  # pushed to the lower bound, not below
    nearly_unbounded = _run(kind, log, mass_bounds_kg=(1.0, 1e9))
    assert nearly_unbounded["mass_kg"].min() == 1.0              # without it: below any physical mass
    signed = _run(kind, log, require_sign_agreement=True)
    assert not signed["updated"].any() and signed["gated"].all()
    np.testing.assert_array_equal(signed["mass_kg"], 20000.0)


def test_outliers_do_not_release_the_offset_of_mffrls_offset():
    """Cruising on a constant grade, φ barely varies: c must stay frozen (offset 0, mass = MFFRLS's).
    One-sample accelerometer spikes (the paper's outliers) would give φ a large spread if counted;
    weighted by their Huber weight ψ ≈ 0 they add none."""
    masses = np.full(3, 11000.0)
    log = synthesize(paper_truck(3, masses), 60.0, 0.1, speed=lambda t: 15.0 + 0.0 * masses,
                     slope=lambda t: 0.03 + 0.0 * t + 0.0 * masses, curvature=lambda t: 0.0 * t + 0.0 * masses,
                     accel_noise_std=0.01, torque_noise_rel=0.005, seed=3)
    log.signals["accel_long_mps2"][100::50] += 3.0                 # 11 spikes of +3 m/s² per truck
    offset = _run("mffrls_offset", log)
    assert np.all(offset["offset_mps2"] == 0.0)
    np.testing.assert_allclose(offset["mass_kg"][-1], masses, rtol=0.02)
