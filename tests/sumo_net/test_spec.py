"""Network spec files: the default loads; every bad input names its field and value."""

import copy
import tomllib
from importlib import resources

import pytest

from sumo_net.layout import Layout
from sumo_net.scenario import build_scenario
from sumo_net.spec import ROUTE_CLASSES, NetworkSpec


def _default() -> dict:
    return tomllib.loads(resources.files("sumo_net").joinpath("specs/default.toml").read_text())


def _road(data: dict, road_id: str) -> dict:
    return next(r for r in data["roads"] if r["id"] == road_id)


def test_default_spec_has_the_four_route_classes():
    spec = NetworkSpec.default()
    assert sorted(r.route_class for r in spec.routes) == sorted(ROUTE_CLASSES)
    assert any(r.loop for r in spec.routes)


def test_spec_round_trips_through_a_toml_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(resources.files("sumo_net").joinpath("specs/default.toml").read_text())
    assert NetworkSpec.from_toml(path) == NetworkSpec.default()


def test_grade_of_40_percent_is_rejected():
    data = _default()
    _road(data, "pass")["grades_pct"][1] = 40
    with pytest.raises(ValueError, match=r"road 'pass'.*grade_pct = 40"):
        Layout.from_spec(NetworkSpec.from_dict(data, "x.toml"))


def test_radius_below_truck_turning_radius_is_rejected():
    data = _default()
    _road(data, "pass")["elements"][4]["radius_m"] = 9.0
    with pytest.raises(ValueError, match=r"x.toml: roads\[3\] 'pass': element 4: field 'radius_m' = 9.0"):
        NetworkSpec.from_dict(data, "x.toml")


def test_unknown_route_class_is_rejected():
    data = _default()
    data["routes"][0]["class"] = "autobahn"
    with pytest.raises(ValueError, match=r"x.toml: routes\[0\] 'highway': unknown route class 'class' = 'autobahn'"):
        NetworkSpec.from_dict(data, "x.toml")


@pytest.mark.sumo
def test_missing_spec_file_is_a_file_not_found_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        build_scenario(tmp_path / "nope.toml", None, 0, tmp_path / "out")


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = [unclosed\n")
    with pytest.raises(ValueError, match="broken.toml: not valid TOML"):
        NetworkSpec.from_toml(path)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(colour="red"), "unknown key 'colour'"),
        (lambda d: d.update(step_m=10.0), "step_m = 10.0 must be at most 5 m"),
        (lambda d: d.update(min_radius_m=5.0), "min_radius_m = 5.0 is below the smallest radius a truck can turn"),
        (lambda d: d["routes"][1]["roads"].append("nowhere"), "unknown road 'nowhere'"),
        (lambda d: d["roads"].append(copy.deepcopy(d["roads"][0])), "duplicate road id 'access_a'"),
        (lambda d: d["roads"][0].update(tangents_m=[150]), r"'tangents_m' = \[150\] must list"),
        (lambda d: d["roads"][0].update(speed_cap_kmh=-5), "'speed_cap_kmh' = -5"),
        (lambda d: d["routes"][0].update(loop="yes"), "'loop' = 'yes'"),
    ],
)
def test_bad_spec_values_name_key_and_value(mutate, message):
    data = _default()
    mutate(data)
    with pytest.raises(ValueError, match=message):
        NetworkSpec.from_dict(data, "x.toml")


@pytest.mark.parametrize(
    "mutate, message",
    [
        # a loop that no longer closes
        (lambda d: _road(d, "loop")["elements"][0].update(length_m=1450), "road 'loop': does not arrive at its 'to' node"),
        # a grade jump where a road leaves a node
        (lambda d: _road(d, "coupled")["grades_pct"].__setitem__(0, 2), "first grade 2 % differs from the grade 0 %"),
        # a road from an unknown node
        (lambda d: _road(d, "pass").update({"from": "atlantis"}), "'from' = 'atlantis' is neither"),
        # consecutive roads of a route that do not meet
        (lambda d: d["routes"][3].update(roads=["access_a", "pass"]), "road 'access_a' ends at 'fork' but the next road 'pass'"),
        # a profile longer than its road
        (lambda d: _road(d, "access_a").update(tangents_m=[300, 400]), "'tangents_m' sum 700 m is not shorter than the road"),
    ],
)
def test_inconsistent_layouts_are_rejected(mutate, message):
    data = _default()
    mutate(data)
    with pytest.raises(ValueError, match=message):
        Layout.from_spec(NetworkSpec.from_dict(data, "x.toml"))
