"""Registry and bank: creation, validation errors that name the culprit, mass routing."""

import numpy as np
import pytest

from estimators.bank import EstimatorBank, VariantSpec, default_variants
from estimators.frame import SIGNALS
from estimators.registry import REGISTRY, create


def test_unknown_kind_and_hyperparameter_are_named():
    with pytest.raises(ValueError, match="nope"):
        create("nope")
    with pytest.raises(ValueError, match="lambda_"):
        create("mffrls", lambda_=0.99)
    with pytest.raises(ValueError, match="forgetting"):
        create("ffrls", forgetting=1.5)
    with pytest.raises(ValueError, match="transition"):
        create("imm_ckf", transition=((0.9, 0.2), (0.0, 1.0)))


def test_bank_validation_names_duplicates_and_mass_sources():
    with pytest.raises(ValueError, match="'a'"):
        EstimatorBank([VariantSpec("a", "mffrls"), VariantSpec("a", "ffrls")])
    with pytest.raises(ValueError, match="ghost"):
        EstimatorBank([VariantSpec("s", "ckf_dynamic", mass_source="ghost")])
    with pytest.raises(ValueError, match="colour"):
        EstimatorBank([{"name": "x", "kind": "ffrls", "colour": "red"}])


def test_default_bank_runs_every_estimator_and_two_variants_differ(small_log):
    variants = [*default_variants(), VariantSpec("mffrls_fast", "mffrls", {"forgetting": 0.99}),
                VariantSpec("imm_true", "imm_ckf", mass_source="true")]
    assert {v.kind for v in variants} == set(REGISTRY)
    bank = EstimatorBank(variants).bind(small_log.vehicle)
    for frame in small_log.frames():
        out = bank.step(frame)
    assert set(out) == {v.name for v in variants}
    for name, est in bank.estimators_.items():
        assert set(out[name]) == set(est.outputs)
        assert all(a.shape == (4,) for a in out[name].values())
    assert not np.allclose(out["mffrls"]["mass_kg"], out["mffrls_fast"]["mass_kg"])
    assert np.allclose(out["mffrls"]["mass_kg"], small_log.vehicle.mass_true_kg, rtol=0.05)


def test_inactive_slot_state_is_kept(small_log):
    est = create("imm_ckf").bind(small_log.vehicle)
    mass = small_log.vehicle.mass_true_kg
    for k in range(200):
        est.step(small_log.frame(k), mass)
    before = [a.copy() for a in (*est.state_, est.mu_)]
    frame = small_log.frame(200)
    frame.active[:] = [True, False, True, False]
    out = est.step(frame, mass)
    assert not out["updated"][1] and not out["gated"][1]
    for b, a in zip(before, (*est.state_, est.mu_)):
        np.testing.assert_array_equal(b[..., 1], a[..., 1])


def test_a_quantity_the_signals_do_not_support_is_nan_and_the_rest_unchanged(small_log):
    """Without an accelerometer: FFRLS mass and the CKF slope are NaN; rls_mf (torque balance only) is untouched."""
    variants = [VariantSpec("mffrls", "mffrls"), VariantSpec("rls_mf", "rls_mf"),
                VariantSpec("ckf", "ckf_dynamic", mass_source="mffrls")]
    no_accel = set(SIGNALS) - {"accel_long_mps2"}
    full = EstimatorBank(variants).bind(small_log.vehicle)
    lacking = EstimatorBank(variants, signals=no_accel).bind(small_log.vehicle)
    assert full.unsupported_ == {}
    assert lacking.unsupported_ == {"mffrls": ("mass_kg", "mass_var_kg2"), "ckf": ("slope_rad", "slope_var_rad2")}
    steps = 0
    for frame in small_log.frames():
        expected, got = full.step(frame), lacking.step(frame)
        for name, outputs in expected.items():
            for output, values in outputs.items():
                if output in lacking.unsupported_.get(name, ()):
                    assert np.isnan(got[name][output]).all()
                    assert np.isfinite(values).any() or steps < 5  # the number the mask replaces existed
                else:
                    np.testing.assert_array_equal(got[name][output], values)
        steps += 1
    assert steps > 100
