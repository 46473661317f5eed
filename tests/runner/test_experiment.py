"""Experiments: the built-in default meets issue item 5, ids are content hashes, paths resolve, errors name things."""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

import pytest

from estimators.bank import VariantSpec
from estimators.registry import REGISTRY
from runner.experiment.configs import RunConfig
from runner.experiment.schema import ExperimentError, load_experiment, parse_experiment
from runner.truck.faults import paper_faults
from sumo_net.spec import ROUTE_CLASSES, NetworkSpec
from sumo_net.trucks import TRUCK_CLASSES


@pytest.fixture(scope="module")
def default():
    return load_experiment(None)


def test_default_experiment_is_a_fleet_of_both_classes_with_spread_loads_on_every_route_class(default):
    assert default.fleet.n_trucks >= 48
    shares = dict(default.fleet.class_shares)
    assert set(shares) == set(TRUCK_CLASSES) and all(w > 0 for w in shares.values())
    assert default.fleet.load_mode == "uniform"  # from empty to full payload
    assert default.fleet.route_weights is None or all(w > 0 for _, w in default.fleet.route_weights)
    assert {route.route_class for route in default.network.routes} == set(ROUTE_CLASSES)
    assert default.network_source == "default"


def test_default_experiment_runs_twenty_minutes_with_paper_faults_on_some_trucks_and_every_estimator(default):
    assert default.run.duration_s >= 20 * 60
    kinds = {spec.kind for spec in default.faults}
    assert {"outlier", "burst"} <= kinds
    assert all(0 < spec.share < 1 for spec in default.faults)
    paper = {v.name: v for v in default.estimators if not v.params}
    assert set(REGISTRY) <= set(paper), "every kind runs with the paper's parameters, named after it"
    assert all(paper[kind].kind == kind for kind in REGISTRY)
    assert len({v.name for v in default.estimators}) == len(default.estimators)
    assert default.source == "<built-in default experiment>"


def test_empty_document_takes_every_default():
    experiment = parse_experiment({}, "empty.toml", Path.cwd())
    assert experiment.run == RunConfig() and experiment.seed == 1
    assert experiment.faults == [] and [v.kind for v in experiment.estimators] == list(REGISTRY)
    assert experiment.network == NetworkSpec.default()


def test_paper_faults_shorthand_gives_the_papers_cases():
    experiment = parse_experiment({"faults": "paper"}, "f.toml", Path.cwd())
    assert experiment.faults == paper_faults()


def test_tables_become_validated_configs():
    doc = {
        "name": "custom",
        "seed": 9,
        "run": {"duration_s": 30, "record_every": 2, "sumo_options": ["--threads", "1"]},
        "sensors": {"accel_noise_mps2": 0.0},
        "estimators": [{"name": "robust", "kind": "mffrls", "params": {"huber_c": 150.0}}],
        "scoring": {"warmup_s": 5},
    }
    experiment = parse_experiment(doc, "c.toml", Path.cwd())
    assert experiment.run.duration_s == 30.0 and isinstance(experiment.run.duration_s, float)
    assert experiment.run.record_every == 2 and experiment.run.sumo_options == ("--threads", "1")
    assert experiment.run.n_steps == 300
    assert experiment.sensors.accel_noise_mps2 == 0.0
    assert experiment.estimators == [VariantSpec("robust", "mffrls", {"huber_c": 150.0})]
    assert experiment.scoring.warmup_s == 5.0


def test_run_id_is_a_content_hash_of_the_document():
    a = parse_experiment({"name": "x", "seed": 1}, "a.toml", Path.cwd())
    b = parse_experiment({"seed": 1, "name": "x"}, "b.toml", Path("/"))
    c = parse_experiment({"name": "x", "seed": 2}, "a.toml", Path.cwd())
    assert a.run_id == b.run_id and a.run_id.startswith("x-")
    assert a.run_id != c.run_id


def test_network_spec_path_is_resolved_against_the_experiment_folder(tmp_path):
    spec_file = tmp_path / "nets" / "mine.toml"
    spec_file.parent.mkdir()
    with resources.as_file(resources.files("sumo_net.specs").joinpath("default.toml")) as source:
        shutil.copy(source, spec_file)
    experiment_file = tmp_path / "exp.toml"
    experiment_file.write_text('[network]\nspec = "nets/mine.toml"\n')
    experiment = load_experiment(experiment_file)
    assert experiment.network_source == str(spec_file.resolve())
    assert experiment.network == NetworkSpec.from_toml(spec_file)
    assert experiment.source == str(experiment_file)


def test_experiment_error_is_a_value_error_naming_source_table_key_and_value():
    with pytest.raises(ExperimentError) as caught:
        parse_experiment({"run": {"step_s": 2.5}}, "steps.toml", Path.cwd())
    assert isinstance(caught.value, ValueError)
    assert all(part in str(caught.value) for part in ("steps.toml", "[run]", "step_s", "2.5"))


@pytest.mark.parametrize(
    "doc,parts",
    [
        ({"name": "two words"}, ["name", "'two words'"]),
        ({"seed": -3}, ["seed", "-3"]),
        ({"seed": True}, ["seed", "True"]),
        ({"run": [1, 2]}, ["[run]", "[1, 2]"]),
        ({"run": {"record_every": 0}}, ["record_every", "0"]),
        ({"run": {"capacity": -2}}, ["capacity", "-2"]),
        ({"scoring": {"converged_tolerance": 1.5}}, ["converged_tolerance", "1.5"]),
        ({"faults": "some"}, ["faults", "'some'"]),
        ({"estimators": []}, ["estimators"]),
        ({"estimators": [{"name": "a", "kind": "mffrls"}, {"name": "a", "kind": "ffrls"}]}, ["duplicate", "'a'"]),
        ({"estimators": [{"name": "s", "kind": "ckf_dynamic", "mass_source": "nobody"}]}, ["mass_source", "nobody"]),
        ({"fleet": {"classes": {"bus_12t": 1.0}}}, ["classes", "bus_12t"]),
    ],
    ids=["name", "seed-negative", "seed-bool", "run-not-table", "record-every", "capacity", "tolerance",
         "faults-word", "estimators-empty", "estimators-duplicate", "mass-source", "truck-class"],
)
def test_invalid_values_are_rejected_naming_key_and_value(doc, parts):
    with pytest.raises(ExperimentError) as caught:
        parse_experiment(doc, "bad.toml", Path.cwd())
    message = str(caught.value)
    assert message.startswith("bad.toml")
    for part in parts:
        assert part in message, f"{part!r} not in {message!r}"


def test_missing_experiment_file_raises_file_not_found_naming_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="absent.toml"):
        load_experiment(tmp_path / "absent.toml")


def test_config_hash_follows_what_runs_not_how_it_is_spelled():
    implicit = parse_experiment({"name": "x"}, "a.toml", Path.cwd())
    explicit = parse_experiment({"name": "x", "run": {"rows_per_chunk": RunConfig().rows_per_chunk}}, "b.toml", Path.cwd())
    longer = parse_experiment({"name": "x", "run": {"duration_s": 1300.0}}, "a.toml", Path.cwd())
    assert implicit.run_id != explicit.run_id  # the document differs ...
    assert implicit.config_hash == explicit.config_hash  # ... what runs does not
    assert longer.config_hash != implicit.config_hash
    assert len(implicit.config_hash) == 64 and int(implicit.config_hash, 16) >= 0


def test_config_hash_covers_the_network_spec_files_content(tmp_path):
    with resources.as_file(resources.files("sumo_net.specs").joinpath("default.toml")) as source:
        text = Path(source).read_text()
    (tmp_path / "net.toml").write_text(text)
    (tmp_path / "exp.toml").write_text('[network]\nspec = "net.toml"\n')
    before = load_experiment(tmp_path / "exp.toml")
    assert before.config_hash == parse_experiment({"network": {"spec": "default"}}, "d.toml", Path.cwd()).config_hash
    (tmp_path / "net.toml").write_text(text.replace("lateral_accel_mps2 = 1.5", "lateral_accel_mps2 = 1.4", 1))
    after = load_experiment(tmp_path / "exp.toml")
    assert after.network.lateral_accel_mps2 == 1.4
    assert after.run_id == before.run_id and after.config_hash != before.config_hash


def test_one_experiment_is_not_a_grid():
    with pytest.raises(ExperimentError, match=r"g\.toml: has a \[grid\].*massgrade batch"):
        parse_experiment({"grid": {"seed": [1, 2]}}, "g.toml", Path.cwd())


def test_a_users_net_is_validated_and_hashed_by_its_content(tmp_path):
    net = tmp_path / "mine.net.xml"
    net.write_text("<net/>\n")
    doc = {"network": {"net": "mine.net.xml", "routes": {"up": ["e1", "e2"]}}}
    experiment = parse_experiment(doc, "u.toml", tmp_path)
    assert experiment.network.net_file == net.resolve() and experiment.network_source == str(net.resolve())
    assert experiment.network.routes == (("up", ("e1", "e2")),) and experiment.network.name == "mine"
    before = experiment.config_hash
    net.write_text("<net version='2'/>\n")
    assert parse_experiment(doc, "u.toml", tmp_path).config_hash != before
    bad = [
        ({"net": "gone.net.xml", "routes": {"up": ["e1"]}}, ["u.toml", "net", "'gone.net.xml'", "not found"]),
        ({"net": "mine.net.xml", "routes": ["e1"]}, ["u.toml", "routes", "['e1']", "route name"]),
        ({"net": "mine.net.xml", "routes": {"up": []}}, ["routes.up", "[]"]),
        ({"net": "mine.net.xml", "routes": {"up": ["e1"]}, "spec": "x"}, ["unknown key 'spec'", "net, routes"]),
        ({"net": "mine.xml", "routes": {"up": ["e1"]}}, ["net = 'mine.xml'", ".net.xml"]),
    ]
    for table, parts in bad:
        with pytest.raises(ExperimentError) as caught:
            parse_experiment({"network": table}, "u.toml", tmp_path)
        assert all(part in str(caught.value) for part in parts), str(caught.value)
