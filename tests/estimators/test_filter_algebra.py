"""Closed-form filter algebra against the Kalman filter, the IMM degenerate case, long-run covariance health."""

import numpy as np
import pytest

from estimators.slope import METHODS
from estimators.registry import create
from estimators.slope import KinematicModel
from estimators.synthetic import coupled_log


class LinearLaw:
    """α = a0 + a1 v + a2 β: makes f and h linear, so CKF and EKF must equal the Kalman filter."""

    def __init__(self, a0, a1, a2):
        self.a0, self.a1, self.a2 = a0, a1, a2

    def value(self, v, b):
        return self.a0 + self.a1 * v + self.a2 * b

    def partials(self, v, b):
        return self.a1 + 0.0 * v, self.a2 + 0.0 * b


def kalman_step(x, P, a, dt, Q, R, z):
    """Textbook KF with numpy matrices: x = F x + u, z = H x + c."""
    a0, a1, a2 = a
    F = np.array([[1 + dt * a1, dt * a2], [0, 1]])
    x = F @ x + np.array([dt * a0, 0.0])
    P = F @ P @ F.T + np.diag(Q)
    H = np.array([[1.0, 0.0], [a1, a2]])
    S = H @ P @ H.T + np.diag(R)
    K = P @ H.T @ np.linalg.inv(S)
    x = x + K @ (z - H @ x - np.array([0.0, a0]))
    return x, P - K @ S @ K.T


@pytest.mark.parametrize("method", ["ckf", "ekf"])
def test_cubature_and_extended_filters_equal_kalman_filter_on_linear_model(method):
    rng = np.random.default_rng(3)
    n, dt, Q, R = 5, 0.1, (0.3, 1e-3), (0.02, 0.05)
    a = (rng.normal(size=n), rng.normal(-0.1, 0.05, size=n), rng.normal(-9.8, 0.5, size=n))
    law = LinearLaw(*a)
    state = (rng.normal(10, 2, n), rng.normal(0, 0.05, n), np.full(n, 1.0), np.full(n, 0.01), np.full(n, 0.02))
    ref = [(np.array([state[0][i], state[1][i]]), np.array([[1.0, 0.01], [0.01, 0.02]])) for i in range(n)]
    algebra = METHODS[method]
    for _ in range(50):
        z = rng.normal(10, 1, n), rng.normal(0, 1, n)
        state, _, _ = algebra.update(algebra.predict(state, law, dt, Q), law, z[0], z[1], R)
        for i in range(n):
            ref[i] = kalman_step(*ref[i], [c[i] for c in a], dt, Q, R, np.array([z[0][i], z[1][i]]))
            x, P = ref[i]
            np.testing.assert_allclose([state[0][i], state[1][i]], x, atol=1e-10, rtol=0)
            np.testing.assert_allclose([state[2][i], state[3][i], state[4][i]], [P[0, 0], P[0, 1], P[1, 1]],
                                       atol=1e-10, rtol=0)


def test_imm_of_two_identical_models_equals_the_single_filter(small_log):
    imm = create("imm_ckf").bind(small_log.vehicle)
    imm.models_ = (KinematicModel(), KinematicModel())
    single = create("ckf_kinematic").bind(small_log.vehicle)
    for frame in small_log.frames():
        a, b = imm.step(frame, small_log.vehicle.mass_true_kg), single.step(frame)
        np.testing.assert_allclose(a["slope_rad"], b["slope_rad"], atol=1e-12, rtol=0)
        np.testing.assert_allclose(a["slope_var_rad2"], b["slope_var_rad2"], rtol=1e-10)
        np.testing.assert_array_equal(a["updated"], b["updated"])
    # identical likelihoods: μ follows the Markov chain to its stationary law (1/3, 2/3)
    np.testing.assert_allclose(a["p_kinematic"], 1.0 / 3.0, atol=1e-6)


def _faulty_log(n_steps, seed):
    log = coupled_log(n=8, duration_s=n_steps * 0.1, seed=seed, accel_noise_std=0.05, torque_noise_rel=0.02,
                      speed_noise_std=0.01)
    rng = np.random.default_rng(seed)
    s = log.signals
    spikes = rng.random(s["accel_long_mps2"].shape) < 0.002
    s["accel_long_mps2"][spikes] += rng.normal(0, 3.0, spikes.sum())
    for start in range(3000, n_steps, 9000):                      # noise bursts of 5 s
        s["wheel_speed_mps"][start:start + 50] += rng.normal(0, 0.5, (50, 8))
    drop = rng.random(s["wheel_speed_mps"].shape) < 0.01
    s["wheel_speed_mps"][drop] = np.nan
    for start in range(6000, n_steps, 12000):                     # stuck torque for 3 s
        s["engine_torque_Nm"][start:start + 30] = s["engine_torque_Nm"][start]
    return log


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["imm_ckf", "ekf_dynamic"])
def test_covariances_stay_symmetric_positive_definite_for_ten_truck_hours(kind):
    n_steps = 45_000                                              # × 8 trucks = 10 h at 10 Hz
    log = _faulty_log(n_steps, seed=11)
    est = create(kind).bind(log.vehicle)
    mass = log.vehicle.mass_true_kg * 1.05
    worst = np.inf
    for frame in log.frames():
        est.step(frame, mass)
        det = est.P00_ * est.P11_ - est.P01_**2
        worst = min(worst, det.min(), est.P00_.min(), est.P11_.min())
    assert np.isfinite(worst) and worst > 0
    assert np.all(np.isfinite(est.b_)) and np.all(np.abs(est.b_) < 0.3)
