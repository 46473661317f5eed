"""Presets: each named set defined once, the tuned R what its derivation gives, explicit keys overriding,
an unknown preset naming the presets the kind has."""

import tomllib
from importlib import resources

import numpy as np
import pytest

from estimators.bank import EstimatorBank, VariantSpec, preset_variants
from estimators.presets import (PRESETS, SLOPE_FILTER_KINDS, TUNED_IMM, TUNED_SLOPE, preset_params, presets_of,
                                wheel_speed_measurement_noise)
from estimators.registry import REGISTRY, create


def test_the_tuned_measurement_noise_is_its_derivation_to_six_digits():
    derived = wheel_speed_measurement_noise(0.02, 0.01, 0.1)
    assert derived == pytest.approx((0.02**2 + 0.01**2 / 12, 2 * (0.02**2 + 0.01**2 / 12) / 0.01), rel=1e-15)
    np.testing.assert_allclose(TUNED_SLOPE["measurement_noise"], derived, rtol=1e-6, atol=0.0)
    assert TUNED_SLOPE["measurement_noise"] != derived  # the rounded numbers the experiment files gave


def test_tuned_covers_the_slope_filters_and_paper_every_built_in_kind_with_its_defaults():
    assert PRESETS["tuned"] == {**{kind: TUNED_SLOPE for kind in SLOPE_FILTER_KINDS}, "imm_ckf": TUNED_IMM}
    assert TUNED_IMM == {**TUNED_SLOPE, "transition": ((0.995, 0.005), (0.005, 0.995))}
    assert set(PRESETS["paper"]) == set(REGISTRY)  # the map-aided kinds: estimators.presets.MAP_AIDED_PRESETS
    for kind, (cls, defaults) in REGISTRY.items():
        by_preset = create(kind, **preset_params(kind, "paper"))
        assert repr(by_preset) == repr(create(kind)) == repr(cls(**defaults))
        expected = ["paper"] + [name for name in ("tuned", "best", "can_only") if kind in PRESETS[name]]
        assert sorted(presets_of(kind)) == sorted(expected)


def test_best_names_the_joint_filters_the_offset_regression_and_the_tuned_imm():
    assert PRESETS["best"] == {"joint_ekf": {}, "joint_ekf_calibrated": {}, "mffrls_offset": {}, "imm_ckf": TUNED_IMM}
    assert [v.name for v in preset_variants("best")] == ["joint_ekf_best", "joint_ekf_calibrated_best",
                                                         "mffrls_offset_best", "imm_ckf_best"]


def test_explicit_params_override_single_keys_of_the_preset():
    variant = VariantSpec("gate9", "imm_ckf", {"gate": (0.0, 9.21)}, preset="tuned")
    assert variant.resolved_params() == {**TUNED_IMM, "gate": (0.0, 9.21)}
    assert variant.resolved() == VariantSpec("gate9", "imm_ckf", {**TUNED_IMM, "gate": (0.0, 9.21)}, preset="tuned")
    pasted = VariantSpec("gate9", "imm_ckf", {**TUNED_IMM, "gate": [0.0, 9.21]})
    assert variant.settings() == {**pasted.settings(), "params": variant.resolved_params()}
    assert create("imm_ckf", **variant.resolved_params()).gate == (0.0, 9.21)


def test_an_unknown_preset_names_the_presets_of_the_kind():
    with pytest.raises(ValueError, match=r"^estimator kind 'mffrls' has no preset 'tuned'; its presets: paper$"):
        VariantSpec("m", "mffrls", preset="tuned").resolved_params()
    with pytest.raises(ValueError, match=r"no preset 'fast'; its presets: paper, tuned"):
        EstimatorBank([VariantSpec("mffrls", "mffrls"), VariantSpec("k", "ckf_kinematic", preset="fast")])
    with pytest.raises(ValueError, match=r"no built-in preset 'fast'; presets: paper, tuned"):
        preset_variants("fast")


def test_preset_variants_run_as_the_tuned_variants(small_log):
    variants = preset_variants("tuned")
    assert [(v.name, v.kind, v.preset) for v in variants] == [
        (f"{kind}_tuned", kind, "tuned") for kind in PRESETS["tuned"]]
    bank = EstimatorBank([VariantSpec("mffrls", "mffrls"), *variants]).bind(small_log.vehicle)
    assert bank.estimators_["imm_ckf_tuned"].transition == TUNED_IMM["transition"]
    assert bank.estimators_["ckf_kinematic_tuned"].process_noise_basis == "second"


def _pastes(params: dict, preset: dict) -> bool:
    return bool(preset) and all(key in params and np.array_equal(params[key], value) for key, value in preset.items())


def test_no_shipped_experiment_pastes_a_preset():
    files = [resources.files("runner.experiment.builtin").joinpath("default.toml")]
    files += [f for f in resources.files("runner.paper.experiments").iterdir() if f.name.endswith(".toml")]
    tables = [t for f in files for t in tomllib.loads(f.read_text()).get("estimators", [])]
    assert len(tables) > 40 and sum(t.get("preset") == "tuned" for t in tables) == 26
    for table in tables:
        for name, preset in presets_of(table["kind"]).items():
            assert not _pastes(table.get("params", {}), preset), (table["name"], name)
