"""Fleet: validation, draw by shares and seed, route-file round trip."""

import numpy as np
import pytest

from sumo_net.fleet import draw_fleet, read_fleet, write_routes
from sumo_net.fleet_spec import FleetSpec
from sumo_net.trucks import RIGID_6T, TRACTOR_40T

ROUTES = ["highway", "mountain_pass", "rolling", "coupled"]
STARTS = {"highway": "a_0", "mountain_pass": "a_0", "rolling": "loop_0", "coupled": "a_0"}


def test_defaults_are_48_trucks_half_and_half_on_all_routes():
    fleet = FleetSpec.validate({})
    entries = draw_fleet(fleet, ROUTES, STARTS, seed=3)
    classes = [e.truck.name for e in entries]
    assert len(entries) == 48 and classes.count("rigid_6t") == 24
    assert {r: [e.route for e in entries].count(r) for r in ROUTES} == {r: 12 for r in ROUTES}
    for e in entries:
        assert 0 <= e.load_kg <= e.truck.max_payload_kg and e.mass_kg == e.truck.curb_mass_kg + e.load_kg


def test_fixed_loads_cycle_within_each_class():
    fleet = FleetSpec.validate({"n_trucks": 6, "classes": {"rigid_6t": 1}, "load": {"kg": [0, 3000, 5000]}})
    entries = sorted(draw_fleet(fleet, ROUTES, STARTS, seed=1), key=lambda e: e.truck_id)
    assert [e.load_kg for e in entries] == [0, 3000, 5000, 0, 3000, 5000]
    fractions = FleetSpec.validate({"n_trucks": 2, "classes": {"tractor_40t": 1}, "load": {"fraction": [0.5]}})
    assert {e.load_kg for e in draw_fleet(fractions, ROUTES, STARTS, seed=1)} == {0.5 * TRACTOR_40T.max_payload_kg}


def test_trucks_on_the_same_first_edge_leave_spaced():
    fleet = FleetSpec.validate({"n_trucks": 20, "depart_spacing_s": 4.0})
    entries = draw_fleet(fleet, ROUTES, STARTS, seed=5)
    for edge in set(STARTS.values()):
        departs = sorted(e.depart_s for e in entries if STARTS[e.route] == edge)
        assert np.allclose(np.diff(departs), 4.0)
    assert [e.depart_s for e in entries] == sorted(e.depart_s for e in entries)


def test_same_seed_same_fleet_other_seed_other_loads():
    fleet = FleetSpec.validate({})
    a, b, c = (draw_fleet(fleet, ROUTES, STARTS, seed=s) for s in (11, 11, 12))
    assert a == b
    assert [e.load_kg for e in a] != [e.load_kg for e in c]


def test_route_file_round_trip(tmp_path):
    fleet = FleetSpec.validate({"n_trucks": 10, "loop_repeats": 4})
    entries = draw_fleet(fleet, ROUTES, STARTS, seed=2)
    path = write_routes(entries, {r: [STARTS[r], "x_1"] for r in ROUTES}, {"rolling"}, 4, tmp_path / "f.rou.xml")
    back = read_fleet(path)
    assert back == {e.vehicle_id: e for e in entries}
    assert 'repeat="3"' in path.read_text()


@pytest.mark.parametrize(
    "data, message",
    [
        ({"trucks": 3}, "unknown key 'trucks'"),
        ({"n_trucks": 0}, "n_trucks = 0"),
        ({"classes": {"bus": 1}}, "unknown truck class 'bus'"),
        ({"classes": {"rigid_6t": -1}}, "'rigid_6t' = -1"),
        ({"load": {"kg": [-100]}}, "load.kg value -100 is negative"),
        ({"load": {"kg": [6000]}}, "load.kg value 6000 is above the max payload of rigid_6t"),
        ({"load": {"fraction": [1.5]}}, "load.fraction value 1.5 is above 1"),
        ({"load": "gaussian"}, "load = 'gaussian'"),
        ({"loop_repeats": 0}, "loop_repeats = 0"),
        ({"depart_spacing_s": -1}, "depart_spacing_s = -1"),
    ],
)
def test_bad_fleet_values_name_key_and_value(data, message):
    with pytest.raises(ValueError, match=message):
        FleetSpec.validate(data, "exp.toml [fleet]")


def test_unknown_route_is_rejected():
    fleet = FleetSpec.validate({"routes": {"motorway": 1}})
    with pytest.raises(ValueError, match="unknown route 'motorway'"):
        draw_fleet(fleet, ROUTES, STARTS, seed=0)


def test_read_fleet_names_file_and_vtype_on_bad_params(tmp_path):
    entries = draw_fleet(FleetSpec.validate({"n_trucks": 2, "classes": {"rigid_6t": 1}}), ROUTES, STARTS, seed=0)
    path = write_routes(entries, {r: ["e"] for r in ROUTES}, set(), 1, tmp_path / "f.rou.xml")
    text = path.read_text()
    broken = tmp_path / "broken.rou.xml"
    broken.write_text(text.replace(f'key="massgrade.wheel_radius_m" value="{RIGID_6T.wheel_radius_m!r}"',
                                   'key="massgrade.wheel_radius_m" value="big"', 1))
    with pytest.raises(ValueError, match=r"broken.rou.xml: vType 'vt_truck_00\d'.*wheel_radius_m"):
        read_fleet(broken)
    missing = tmp_path / "missing.rou.xml"
    missing.write_text(text.replace('<param key="massgrade.final_drive"', '<param key="other"', 1))
    with pytest.raises(ValueError,
                       match=r"missing\.rou\.xml: vType 'vt_truck_00.': missing vType param 'massgrade\.final_drive'"):
        read_fleet(missing)
    heavy = tmp_path / "heavy.rou.xml"
    heavy.write_text(text.replace(f'mass="{entries[0].mass_kg!r}"', 'mass="99999.0"', 1))
    with pytest.raises(ValueError, match=r"heavy\.rou\.xml: vType .* 'mass' = 99999\.0 differs"):
        read_fleet(heavy)
    with pytest.raises(FileNotFoundError, match=r"none\.rou\.xml"):
        read_fleet(tmp_path / "none.rou.xml")
