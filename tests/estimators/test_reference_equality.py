"""Batched filters equal their per-truck filterpy twins step for step, for trucks with different inputs.

Every test runs twice: on the compiled kernels and on the numpy reference.
"""

import numpy as np
import pytest

from estimators.frame import VEHICLE_FIELDS
from estimators.kernels import using
from estimators.reference.filterpy_twins import IMMTwin, SlopeTwin
from estimators.reference.rls_loop import ScalarMFFRLS, ScalarMFFRLSOffset, ScalarRLSMultipleForgetting
from estimators.registry import create
from estimators.presets import TUNED_IMM, TUNED_SLOPE

#: The tuned IMM with a different Q for the dynamic model, so that per-model Q is exercised too.
_IMM_TUNED_TWO_Q = {**TUNED_IMM, "dynamic_process_noise": (3e-2, 1e-4)}
#: A divergence monitor quick enough that the wheel-speed burst of the tests makes it re-initialise filters.
_QUICK_RESET = {"reset_after_s": 0.3}


@pytest.fixture(params=["numba", "numpy"], autouse=True)
def kernel_backend(request):
    """The implementation the test runs on."""
    with using(request.param):
        yield request.param


def _vehicle_rows(veh):
    return [{f: float(getattr(veh, f)[i]) for f in VEHICLE_FIELDS} for i in range(veh.n_slots)]


def _with_dropouts(log):
    """Knock out some readings and slots so the NaN / inactive paths are exercised."""
    sig = log.signals
    sig["wheel_speed_mps"][50:53, 1] = np.nan
    sig["engine_torque_Nm"][80:85, 2] = np.nan
    sig["active"][100:110, 3] = False
    sig["brake"][120:135, 0] = True         # the dynamic model falls back to the kinematic law
    sig["shifting"][140:150, 1] = True
    sig["gear_ratio"][140:150, 1] = np.nan
    return log


@pytest.mark.parametrize("params", [{}, TUNED_SLOPE, {**TUNED_SLOPE, **_QUICK_RESET}],
                         ids=["paper", "tuned", "tuned_quick_reset"])
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["ckf_kinematic", "ckf_dynamic", "ekf_kinematic", "ekf_dynamic"])
def test_single_filters_equal_filterpy_twins(small_log, kind, params):
    log = _with_dropouts(small_log)
    log.signals["wheel_speed_mps"][300:320] += 0.3       # a burst the χ² gate rejects
    est = create(kind, **params).bind(log.vehicle)
    method, model = kind.split("_")
    twins = [SlopeTwin(method, model, est.get_params(), row) for row in _vehicle_rows(log.vehicle)]
    mass = log.vehicle.mass_true_kg * 1.03
    n_updates = n_gated = n_resets = 0
    for k in range(600):
        frame = log.frame(k)
        out = est.step(frame, mass)
        for i, twin in enumerate(twins):
            slope, var, updated, gated, reset = twin.step(frame, i, mass[i])
            assert out["slope_rad"][i] == pytest.approx(slope, abs=1e-10, rel=1e-9), (k, i)
            assert out["slope_var_rad2"][i] == pytest.approx(var, rel=1e-8), (k, i)
            assert (out["updated"][i], out["gated"][i], out["reset"][i]) == (updated, gated, reset), (k, i)
        n_updates += out["updated"].sum()
        n_gated += out["gated"].sum()
        n_resets += out["reset"].sum()
    assert n_updates > 1500 and n_gated > 5  # both branches exercised
    assert (n_resets > 0) == (params.get("reset_after_s") is not None)  # the monitor fires only when quick


@pytest.mark.parametrize("params", [{}, _IMM_TUNED_TWO_Q, {**_IMM_TUNED_TWO_Q, **_QUICK_RESET}],
                         ids=["paper", "tuned", "tuned_quick_reset"])
@pytest.mark.slow
def test_imm_equals_filterpy_imm_twin(small_log, params):
    log = _with_dropouts(small_log)
    log.signals["wheel_speed_mps"][300:320] += 0.3
    est = create("imm_ckf", **params).bind(log.vehicle)
    twins = [IMMTwin(est.get_params(), row) for row in _vehicle_rows(log.vehicle)]
    mass = log.vehicle.mass_true_kg * 0.97
    n_resets = 0
    for k in range(600):
        frame = log.frame(k)
        out = est.step(frame, mass)
        for i, twin in enumerate(twins):
            slope, var, p_kin, updated, gated, reset = twin.step(frame, i, mass[i])
            assert out["slope_rad"][i] == pytest.approx(slope, abs=1e-10, rel=1e-9), (k, i)
            assert out["slope_var_rad2"][i] == pytest.approx(var, rel=1e-8), (k, i)
            assert out["p_kinematic"][i] == pytest.approx(p_kin, abs=1e-9), (k, i)
            assert (out["updated"][i], out["gated"][i], out["reset"][i]) == (updated, gated, reset), (k, i)
        n_resets += out["reset"].sum()
    assert (n_resets > 0) == (params.get("reset_after_s") is not None)


@pytest.mark.parametrize("kind,huber,params", [
    ("ffrls", None, {}), ("mffrls", 200.0, {}),
    ("mffrls", 200.0, {"require_sign_agreement": True, "mass_bounds_kg": (7000.0, 9000.0), "initial_mass_kg": 8000.0})])
def test_batched_rls_equals_scalar_loop(small_log, kind, huber, params):
    log = _with_dropouts(small_log)
    log.signals["accel_long_mps2"][::37] += 0.8  # outliers so that the Huber weight bites
    log.signals["accel_long_mps2"][::53] -= 0.6  # and φ of the opposite sign for the sign gate
    est = create(kind, **params).bind(log.vehicle)
    twins = [ScalarMFFRLS(est.get_params(), huber) for _ in range(log.vehicle.n_slots)]
    rows = _vehicle_rows(log.vehicle)
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            assert out["updated"][i] == twin.step(frame, i, rows[i])
            assert out["mass_kg"][i] == pytest.approx(twin.theta, rel=1e-12)
            assert out["mass_var_kg2"][i] == pytest.approx(twin.P * est.residual_std**2, rel=1e-10)


@pytest.mark.parametrize("params", [{}, {"require_sign_agreement": True, "mass_bounds_kg": (7000.0, 9000.0),
                                         "initial_mass_kg": 8000.0, "offset_min_samples": 300.0}])
def test_batched_mffrls_offset_equals_scalar_matrix_loop(small_log, params):
    log = _with_dropouts(small_log)
    log.signals["accel_long_mps2"][::37] += 0.8
    log.signals["accel_long_mps2"][::53] -= 0.6
    log.signals["accel_long_mps2"] += 0.05                     # an offset to estimate
    est = create("mffrls_offset", **params).bind(log.vehicle)
    twins = [ScalarMFFRLSOffset(est.get_params()) for _ in range(log.vehicle.n_slots)]
    rows = _vehicle_rows(log.vehicle)
    seen_frozen = seen_free = False
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            assert out["updated"][i] == twin.step(frame, i, rows[i]), (k, i)
            mass, var, offset = twin.estimate()
            assert out["mass_kg"][i] == pytest.approx(mass, rel=1e-9), (k, i)
            assert out["mass_var_kg2"][i] == pytest.approx(var, rel=1e-7), (k, i)
            assert out["offset_mps2"][i] == pytest.approx(offset, abs=1e-9), (k, i)
            seen_frozen |= not twin.free
            seen_free |= twin.free
    assert seen_frozen and seen_free


def test_batched_rls_mf_equals_scalar_matrix_loop(small_log):
    log = _with_dropouts(small_log)
    log.signals["accel_long_mps2"][::37] += 0.8
    est = create("rls_mf").bind(log.vehicle)
    twins = [ScalarRLSMultipleForgetting(est.get_params()) for _ in range(log.vehicle.n_slots)]
    rows = _vehicle_rows(log.vehicle)
    n_updates = 0
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            assert out["updated"][i] == twin.step(frame, i, rows[i]), (k, i)
            assert out["mass_kg"][i] == pytest.approx(1.0 / twin.theta[0], rel=1e-10), (k, i)
            assert out["slope_rad"][i] == pytest.approx(np.arcsin(twin.theta[1]), abs=1e-12), (k, i)
            assert out["mass_var_kg2"][i] == pytest.approx(
                est.residual_std**2 * twin.P[0, 0] / twin.theta[0] ** 4, rel=1e-8), (k, i)
        n_updates += out["updated"].sum()
    assert n_updates > 0.9 * log.n_steps * log.vehicle.n_slots - 200
