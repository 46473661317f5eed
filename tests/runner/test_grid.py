"""Grid axes: the Cartesian product of [grid] values, each point a validated experiment with a stable name."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from runner.experiment.schema import ExperimentError, load_experiment, parse_experiment
from runner.experiment.grid import expand_grid, load_grid, run_name, with_value

BASE = {
    "name": "study",
    "seed": 7,
    "run": {"duration_s": 30.0},
    "fleet": {"n_trucks": 2},
    "estimators": [
        {"name": "mffrls", "kind": "mffrls"},
        {"name": "imm_fast", "kind": "imm_ckf", "params": {"gate": [0.0, 13.82]}},
    ],
}
AXES = {
    "seed": [1, 2, 3],
    "fleet.load": ["uniform", {"kg": [0, 3000, 5000]}],
    "sensors.wheel_speed_noise_mps": [0.02, 0.05],
    "estimators.imm_fast.params.gate": [[0.0, 13.82], [0.0, 9.21]],
}


def _grid(axes: dict = AXES, **changes) -> dict:
    return {**BASE, **changes, "grid": axes}


def test_the_grid_expands_to_the_product_with_values_in_place():
    points = expand_grid(_grid(), "g.toml", Path.cwd())
    assert len(points) == 3 * 2 * 2 * 2
    expected = list(itertools.product(*AXES.values()))
    for point, values in zip(points, expected):
        seed, load, noise, gate = values
        assert point.grid_point == dict(zip(AXES, values))
        assert point.seed == seed and point.document["seed"] == seed
        assert (point.fleet.load_mode, point.fleet.load_values) == (
            ("uniform", ()) if load == "uniform" else ("kg", tuple(map(float, load["kg"]))))
        assert point.sensors.wheel_speed_noise_mps == noise
        imm = next(v for v in point.estimators if v.name == "imm_fast")
        assert imm.params["gate"] == gate and imm.kind == "imm_ckf"
        assert point.run.duration_s == 30.0 and "grid" not in point.document
    assert len({p.config_hash for p in points}) == len(points)
    assert len({p.run_id for p in points}) == len(points)


def test_each_point_equals_the_experiment_written_out_by_hand():
    point = expand_grid(_grid(), "g.toml", Path.cwd())[-1]
    by_hand = {**BASE, "seed": 3, "fleet": {"n_trucks": 2, "load": {"kg": [0, 3000, 5000]}},
               "sensors": {"wheel_speed_noise_mps": 0.05},
               "estimators": [BASE["estimators"][0], {**BASE["estimators"][1], "params": {"gate": [0.0, 9.21]}}]}
    written = parse_experiment(by_hand, "g.toml", Path.cwd())
    assert point.run_id == written.run_id and point.config_hash == written.config_hash


def test_names_are_unique_deterministic_and_do_not_depend_on_the_position_in_the_grid():
    names = [run_name(p) for p in expand_grid(_grid(), "g.toml", Path.cwd())]
    assert len(set(names)) == len(names)
    assert names == [run_name(p) for p in expand_grid(_grid(), "g.toml", Path.cwd())]
    assert names[0] == "study-seed1-load_uniform-wheel_speed_noise_mps_0.02-gate_0.0_13.82"
    assert names[-1] == "study-seed3-load_kg_0_3000_5000-wheel_speed_noise_mps_0.05-gate_0.0_9.21"
    wider = {**AXES, "sensors.wheel_speed_noise_mps": [0.01, 0.02, 0.05]}
    assert set(names) < {run_name(p) for p in expand_grid(_grid(wider), "g.toml", Path.cwd())}


def test_axes_ending_alike_are_named_by_their_whole_key_and_long_values_are_shortened():
    axes = {"sensors.accel_noise_mps2": [0.03],
            "run.sumo_options": [["--time-to-teleport", "-1", "--step-method.ballistic", "true"]],
            "estimators.imm_fast.params.gate": [[0.0, 9.21]], "estimators.mffrls.params.gate": [[1.0, 2.0]]}
    doc = _grid(axes, estimators=[{"name": "mffrls", "kind": "imm_ckf", "mass_source": "true"},
                                  {"name": "imm_fast", "kind": "imm_ckf", "mass_source": "true"}])
    (point,) = expand_grid(doc, "g.toml", Path.cwd())
    name = run_name(point)
    assert "-estimators.imm_fast.params.gate_0.0_9.21-estimators.mffrls.params.gate_1.0_2.0" in name
    options = next(part for part in name.split("-accel_noise_mps2_0.03-")[1:]).split("-estimators.")[0]
    assert options.startswith("sumo_options_") and len(options) == len("sumo_options_") + 32
    assert "/" not in name and " " not in name


def test_seeds_from_the_command_line_replace_the_grids_seed_axis():
    points = expand_grid(_grid(), "g.toml", Path.cwd(), seeds=[11, 12])
    assert sorted({p.seed for p in points}) == [11, 12] and len(points) == 2 * 2 * 2 * 2
    plain = expand_grid(dict(BASE), "g.toml", Path.cwd(), seeds=[4, 5])
    assert [run_name(p) for p in plain] == ["study-seed4", "study-seed5"]
    (alone,) = expand_grid(dict(BASE), "g.toml", Path.cwd())
    assert run_name(alone) == "study-seed7" and alone.grid_point == {}
    assert alone.run_id == parse_experiment(dict(BASE), "g.toml", Path.cwd()).run_id
    with pytest.raises(ExperimentError, match=r"^--seeds 4 5 4: lists the seed 4 twice$"):
        expand_grid(dict(BASE), "g.toml", Path.cwd(), seeds=[4, 5, 4])


@pytest.mark.parametrize(
    "axes,parts",
    [
        ({"fleet.load": ["uniform", "heavy"]}, ["g.toml", "[grid]", "'fleet.load'", "'heavy'", "load"]),
        ({"sensors.accel_noise_mps2": [0.03, -1.0]}, ["[grid]", "'sensors.accel_noise_mps2'", "-1.0"]),
        ({"run.duration_s": [10.0, "long"]}, ["[grid]", "'run.duration_s'", "'long'", "wrong type"]),
        ({"seed": [1, -2]}, ["[grid]", "'seed' = -2"]),
        ({"fleet.lod": ["uniform"]}, ["[grid]", "'fleet.lod'", "unknown key 'lod'"]),
        ({"flet.load": ["uniform"]}, ["[grid]", "unknown key 'flet.load'", "fleet"]),
        ({"estimators.imm_slow.params.gate": [[0.0, 1.0]]}, ["[grid]", "imm_slow", "imm_fast"]),
        ({"estimators.imm_fast": [1]}, ["[grid]", "'estimators.imm_fast'", "params"]),
        ({"run.duration_s.x": [1]}, ["[grid]", "'duration_s'", "30.0", "not a table"]),
        ({"seed": 3}, ["[grid]", "'seed' = 3", "non-empty array"]),
        ({"seed": []}, ["[grid]", "'seed' = []", "non-empty array"]),
        ({"seed": [1, 1]}, ["[grid]", "'seed'", "twice"]),
    ],
    ids=["load-word", "noise-negative", "duration-type", "seed-negative", "unknown-leaf", "unknown-table",
         "unknown-variant", "variant-whole", "through-a-value", "not-a-list", "empty", "repeated"],
)
def test_invalid_grid_keys_and_values_are_named(axes, parts):
    with pytest.raises(ExperimentError) as caught:
        expand_grid(_grid(axes), "g.toml", Path.cwd())
    message = str(caught.value)
    assert message.startswith("g.toml: [grid]")
    for part in parts:
        assert part in message, f"{part!r} not in {message!r}"


def test_a_combination_that_is_invalid_only_together_is_named_with_its_whole_point():
    # each value is valid with the base; together a slope filter would take its mass from a slope filter
    estimators = [{"name": "m", "kind": "mffrls", "mass_source": "true"},
                  {"name": "s", "kind": "imm_ckf", "mass_source": "true"}]
    axes = {"estimators.m.kind": ["mffrls", "ckf_kinematic"], "estimators.s.mass_source": ["true", "m"]}
    with pytest.raises(ExperimentError) as caught:
        expand_grid(_grid(axes, estimators=estimators), "g.toml", Path.cwd())
    assert "[grid] 'estimators.m.kind' = 'ckf_kinematic', 'estimators.s.mass_source' = 'm'" in str(caught.value)
    assert "mass_source" in str(caught.value)


def test_with_value_copies_the_document_and_makes_missing_tables():
    changed = with_value(BASE, "sensors.chassis_pitch", False, "g.toml")
    assert changed["sensors"] == {"chassis_pitch": False} and "sensors" not in BASE
    assert with_value(BASE, "estimators.mffrls.params.forgetting", 0.99, "g.toml")["estimators"][0]["params"] == {
        "forgetting": 0.99}
    assert "params" not in BASE["estimators"][0]


def test_a_grid_file_loads_with_load_grid_and_not_as_one_experiment(tmp_path):
    path = tmp_path / "grid.toml"
    path.write_text('name = "g"\n[fleet]\nn_trucks = 2\n[grid]\nseed = [1, 2]\n"fleet.n_trucks" = [2, 4]\n')
    points = load_grid(path)
    assert [run_name(p) for p in points] == ["g-seed1-n_trucks_2", "g-seed1-n_trucks_4", "g-seed2-n_trucks_2",
                                             "g-seed2-n_trucks_4"]
    assert all(p.source == str(path) for p in points)
    with pytest.raises(ExperimentError, match=r"grid\.toml: has a \[grid\]"):
        load_experiment(path)


def test_unquoted_dotted_keys_and_grid_sub_tables_are_the_same_axes_as_quoted_keys(tmp_path):
    quoted = tmp_path / "quoted.toml"
    quoted.write_text('name = "g"\n[grid]\n"fleet.n_trucks" = [2, 4]\n"sensors.wheel_speed_noise_mps" = [0.02, 0.05]\n')
    unquoted = tmp_path / "unquoted.toml"
    unquoted.write_text('name = "g"\n[grid]\nfleet.n_trucks = [2, 4]\nsensors.wheel_speed_noise_mps = [0.02, 0.05]\n')
    sub_tables = tmp_path / "sub_tables.toml"
    sub_tables.write_text('name = "g"\n[grid.fleet]\nn_trucks = [2, 4]\n'
                          '[grid.sensors]\nwheel_speed_noise_mps = [0.02, 0.05]\n')
    expected = [(p.grid_point, p.config_hash) for p in load_grid(quoted)]
    assert len(expected) == 4
    assert [(p.grid_point, p.config_hash) for p in load_grid(unquoted)] == expected
    assert [(p.grid_point, p.config_hash) for p in load_grid(sub_tables)] == expected
    unquoted.write_text('name = "g"\n[grid]\nfleet.n_trucks = [1, "a"]\n')
    with pytest.raises(ExperimentError, match=r"\[grid\] 'fleet.n_trucks' = 'a': \[fleet\]: n_trucks = 'a'"):
        load_grid(unquoted)


def test_an_invalid_experiment_without_grid_is_not_blamed_on_the_grid(tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text('name = "g"\n[fleet]\nn_trucks = -3\n')
    with pytest.raises(ExperimentError, match=r"^[^\[]*plain\.toml: \[fleet\]: n_trucks = -3 must be a positive"):
        load_grid(path)
