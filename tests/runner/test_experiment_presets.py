"""Presets in experiment files: a variant spelled by preset or by its keys is one experiment (run id,
config hash, replay's "as recorded"); explicit keys and grid axes override; bad presets are one line."""

from pathlib import Path

import pytest

from estimators.bank import VariantSpec
from estimators.presets import TUNED_IMM, TUNED_SLOPE
from runner.cli.init import write_default_experiment
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.execute.replay import checked_variants, variants_key
from runner.experiment.grid import expand_grid
from runner.experiment.schema import ExperimentError, load_experiment, parse_experiment, read_experiment_document
from runner.experiment.variants import expand_presets

BASE = {"name": "presets", "fleet": {"n_trucks": 2}}
MFFRLS = {"name": "mffrls", "kind": "mffrls"}


def _experiment(*tables: dict, **top):
    return parse_experiment({**BASE, **top, "estimators": [MFFRLS, *tables]}, "exp.toml", Path.cwd())


def test_the_default_experiment_is_the_same_experiment_spelled_with_pasted_keys():
    doc, source, base = read_experiment_document(None)
    by_preset, pasted = parse_experiment(doc, source, base), parse_experiment(expand_presets(doc), source, base)
    assert sum(t.get("preset") == "tuned" for t in doc["estimators"]) == 6
    assert not any("preset" in t for t in expand_presets(doc)["estimators"])
    assert (by_preset.run_id, by_preset.config_hash) == (pasted.run_id, pasted.config_hash)
    params = {v.name: v.resolved_params() for v in by_preset.estimators}
    assert params["imm_ckf_tuned_true_mass"] == TUNED_IMM and params["ekf_dynamic_tuned"] == TUNED_SLOPE
    assert [v.settings() for v in by_preset.estimators] == [v.settings() for v in pasted.estimators]


def test_explicit_keys_override_the_preset_and_change_the_id_as_pasted_ones_do():
    plain = _experiment({"name": "imm", "kind": "imm_ckf", "preset": "tuned"})
    gate = _experiment({"name": "imm", "kind": "imm_ckf", "preset": "tuned", "params": {"gate": [0.0, 9.21]}})
    pasted = _experiment({"name": "imm", "kind": "imm_ckf", "params": {**TUNED_IMM, "gate": [0.0, 9.21]}})
    assert gate.estimators[1].resolved_params()["gate"] == [0.0, 9.21]
    assert gate.run_id != plain.run_id and gate.config_hash != plain.config_hash
    assert (gate.run_id, gate.config_hash) == (pasted.run_id, pasted.config_hash)


def test_a_grid_axis_overrides_a_key_of_a_preset_variant():
    doc = {**BASE, "estimators": [MFFRLS, {"name": "imm", "kind": "imm_ckf", "preset": "tuned"}],
           "grid": {"estimators.imm.params.gate": [[0.0, 13.82], [0.0, 9.21]]}}
    points = expand_grid(doc, "grid.toml", Path.cwd())
    assert [p.estimators[1].resolved_params()["gate"] for p in points] == [[0.0, 13.82], [0.0, 9.21]]
    assert points[0].estimators[1].resolved_params() == {**TUNED_IMM, "gate": [0.0, 13.82]}
    assert points[0].config_hash == _experiment({"name": "imm", "kind": "imm_ckf", "preset": "tuned"}).config_hash


def test_replay_counts_a_preset_variant_as_recorded_when_a_pasted_one_was_recorded():
    recorded = [VariantSpec("mffrls", "mffrls"), VariantSpec("imm", "imm_ckf", dict(TUNED_IMM))]
    replayed = [VariantSpec("mffrls", "mffrls"), VariantSpec("imm", "imm_ckf", preset="tuned")]
    assert checked_variants(replayed, recorded) == ["mffrls", "imm"]
    assert variants_key(replayed) == variants_key(recorded)
    other = [VariantSpec("mffrls", "mffrls"), VariantSpec("imm", "imm_ckf", {"gate": (0.0, 9.0)}, preset="tuned")]
    assert checked_variants(other, recorded) == ["mffrls"]


@pytest.mark.sumo
@pytest.mark.parametrize("table,message", [
    ({"name": "k", "kind": "mffrls", "preset": "tuned"},
     "exp.toml: [[estimators]] #2 ('k'): preset = 'tuned': estimator kind 'mffrls' has no preset 'tuned'; "
     "its presets: paper"),
    ({"name": "k", "kind": "ckf_kinematic", "preset": "fast"},
     "exp.toml: [[estimators]] #2 ('k'): preset = 'fast': estimator kind 'ckf_kinematic' has no preset 'fast'; "
     "its presets: paper, tuned"),
    ({"name": "k", "kind": "ckf_kinematic", "preset": 3},
     "exp.toml: [[estimators]] #2: field 'preset' must be a non-empty string, got 3"),
    ({"name": "k", "kind": "ckf_kinematic", "preset": "tuned", "params": {"gate": [0.0, -1.0]}},
     "exp.toml: [[estimators]] #2 ('k'): CKFKinematic: hyperparameter gate=[0.0, -1.0] is invalid"),
])
def test_a_bad_preset_is_one_line_naming_file_key_value_and_the_kinds_presets(tmp_path, capsys, table, message):
    with pytest.raises(ExperimentError) as caught:
        _experiment(table)
    assert str(caught.value).startswith(message)
    path = tmp_path / "exp.toml"
    preset = table["preset"] if isinstance(table["preset"], int) else f'"{table["preset"]}"'
    params = '\nparams = { gate = [0.0, -1.0] }' if "params" in table else ""
    path.write_text(f'[[estimators]]\nname = "mffrls"\nkind = "mffrls"\n\n[[estimators]]\nname = "k"\n'
                    f'kind = "{table["kind"]}"\npreset = {preset}{params}\n')
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"massgrade: error: {path}: [[estimators]] #2") and err.count("\n") == 1
    assert message.removeprefix("exp.toml: ") in err.replace(str(path) + ": ", "")


def test_init_writes_the_reference_with_presets_not_pasted_sets(tmp_path):
    text = write_default_experiment(tmp_path).read_text()
    assert text.count('preset = "tuned"') == 6 and "measurement_noise" not in text
    assert load_experiment(tmp_path / "experiment.toml").run_id == load_experiment(None).run_id
