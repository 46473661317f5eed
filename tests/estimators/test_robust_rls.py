"""MFFRLS with a Huber threshold relative to a running MAD scale, and on high-pass filtered signals: scalar twins,
conformance, the scale it tracks, the offset the high-pass removes."""

import numpy as np
import pytest

from estimators.frame import VEHICLE_FIELDS
from estimators.mass import ExcitedMFFRLS, ScaledMFFRLS, ScaledMFFRLSOffset
from estimators.mass.robust import MAD_PER_SIGMA
from estimators.reference.excitation_loop import ScalarExcitedMFFRLS
from estimators.reference.robust_loop import ScalarScaledMFFRLS
from estimators.registry import create
from estimators.synthetic import paper_truck, synthesize
from estimators.testing import check_estimator


def test_scaled_mffrls_equals_scalar_loop(small_log):
    log = small_log
    log.signals["accel_long_mps2"][::37] += 0.8                 # outliers the weight clips
    log.signals["wheel_speed_mps"][50:60, 1] = np.nan
    log.signals["active"][100:110, 3] = False
    est = create("mffrls_scaled", initial_scale_N=300.0).bind(log.vehicle)
    rows = [{f: float(getattr(log.vehicle, f)[i]) for f in VEHICLE_FIELDS} for i in range(log.vehicle.n_slots)]
    twins = [ScalarScaledMFFRLS(est.get_params()) for _ in rows]
    n_clipped = 0
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            assert out["updated"][i] == twin.step(frame, i, rows[i]), (k, i)
            assert out["mass_kg"][i] == pytest.approx(twin.theta, rel=1e-12), (k, i)
            assert est.residual_mad_[i] == pytest.approx(twin.mad, rel=1e-12), (k, i)
        y = est.residual_mad_  # the threshold moved with the scale
        n_clipped += int(np.sum(est.huber_weight(np.full(4, 3.0 * y.max())) < 1.0))
    assert n_clipped > 0


@pytest.mark.parametrize("cls", [ScaledMFFRLS, ScaledMFFRLSOffset])
def test_scaled_kinds_conform(cls):
    assert "hyperparameters" in check_estimator(cls)


def _straight_log(outliers: bool, accel_noise_std: float = 0.08):
    """A straight road with accelerometer noise σ_a = 0.08 m/s² (|r| ≈ m σ_a |n|, median 0.6745 m σ_a),
    and optionally a 3 m/s² accelerometer outlier every 20th sample."""
    masses = np.array([6000.0, 9000.0, 14000.0, 30000.0])
    log = synthesize(paper_truck(4, masses), 600.0, 0.1, speed=lambda t: 12.0 + 2.0 * np.sin(2 * np.pi * t / 25.0),
                     slope=lambda t: 0.04 * np.sin(2 * np.pi * t / 90.0), curvature=lambda t: 0.0 * t,
                     accel_noise_std=accel_noise_std, seed=2)
    if outliers:
        log.signals["accel_long_mps2"][::20] += 3.0
    return log


def _late_mean_scale(kind, log):
    est = create(kind, initial_scale_N=50.0).bind(log.vehicle)
    mads = []
    for frame in log.frames():
        out = est.step(frame)
        mads.append(est.residual_mad_.copy())
    np.testing.assert_allclose(est.residual_scale_N, est.residual_mad_ / MAD_PER_SIGMA)
    return np.mean(mads[-3000:], axis=0), out["mass_kg"]


@pytest.mark.parametrize("kind", ["mffrls_scaled", "mffrls_offset_scaled"])
def test_scale_tracks_the_residual_median_not_its_outliers(kind):
    clean = _straight_log(outliers=False)
    scale, mass = _late_mean_scale(kind, clean)
    np.testing.assert_allclose(scale, MAD_PER_SIGMA * clean.vehicle.mass_true_kg * 0.08, rtol=0.15)
    np.testing.assert_allclose(mass, clean.vehicle.mass_true_kg, rtol=0.05)
    # 5 % outliers of 3 m/s² would raise an RMS scale to about 0.67 m, eight times σ_a m; the MAD moves little
    contaminated, _ = _late_mean_scale(kind, _straight_log(outliers=True))
    assert np.all(contaminated < 1.4 * scale)


@pytest.mark.parametrize("name,value", [("huber_k", 0.0), ("huber_k", -1.0), ("scale_forgetting", 1.0),
                                        ("scale_forgetting", 0.0), ("initial_scale_N", 0.0), ("forgetting", 1.5)])
def test_scaled_rejects_bad_hyperparameters(name, value):
    with pytest.raises(ValueError, match=f"{name}={value}"):
        ScaledMFFRLS(**{name: value})


def test_excited_mffrls_equals_scalar_loop(small_log):
    log = small_log
    log.signals["accel_long_mps2"][::37] += 0.8
    log.signals["accel_long_mps2"] += 0.1                     # an offset the high-pass removes
    log.signals["wheel_speed_mps"][50:60, 1] = np.nan         # a restart of the filters
    log.signals["brake"][120:135, 0] = True
    log.signals["active"][100:110, 3] = False
    est = create("mffrls_excited").bind(log.vehicle)
    rows = [{f: float(getattr(log.vehicle, f)[i]) for f in VEHICLE_FIELDS} for i in range(log.vehicle.n_slots)]
    twins = [ScalarExcitedMFFRLS(est.get_params()) for _ in rows]
    n_updates = 0
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            assert out["updated"][i] == twin.step(frame, i, rows[i]), (k, i)
            assert out["mass_kg"][i] == pytest.approx(twin.theta, rel=1e-9), (k, i)
        n_updates += out["updated"].sum()
    assert 500 < n_updates < 0.9 * log.n_steps * 4      # the excitation gate drops some samples, not all


def test_excited_mffrls_is_blind_to_a_constant_offset():
    log = _straight_log(outliers=False, accel_noise_std=0.02)
    log.signals["accel_long_mps2"] += 0.15                     # biases plain MFFRLS by about −m b / φ̄
    excited, plain = create("mffrls_excited").bind(log.vehicle), create("mffrls").bind(log.vehicle)
    for frame in log.frames():
        out, ref = excited.step(frame), plain.step(frame)
    truth = log.vehicle.mass_true_kg
    assert np.all(np.abs(out["mass_kg"] / truth - 1.0) < 0.05)
    assert np.all(np.abs(ref["mass_kg"] / truth - 1.0) > 2.0 * np.abs(out["mass_kg"] / truth - 1.0))
    assert check_estimator(ExcitedMFFRLS)
    with pytest.raises(ValueError, match="highpass_time_constant_s"):
        ExcitedMFFRLS(highpass_time_constant_s=0.0)
