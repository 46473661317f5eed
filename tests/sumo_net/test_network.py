"""The built default network: size, classes, sharing, loop, speed limits, 3D lanes on the design."""

import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest
import sumolib

from sumo_net.fleet import read_fleet
from sumo_net.scenario import Scenario
from sumo_net.spec import ROUTE_CLASSES, NetworkSpec


@pytest.fixture(scope="module")
def net(default_scenario):
    return sumolib.net.readNet(str(default_scenario.net_file), withInternal=False)


@pytest.fixture(scope="module")
def edges(default_scenario):
    return pd.read_csv(default_scenario.edges_csv)


@pytest.fixture(scope="module")
def truth(default_scenario):
    return pd.read_csv(default_scenario.truth_csv)


@pytest.mark.sumo
def test_scenario_files_exist_with_the_spec_name(default_scenario):
    for path in (default_scenario.net_file, default_scenario.route_file, default_scenario.sumocfg_file,
                 default_scenario.geometry_csv, default_scenario.truth_csv, default_scenario.edges_csv):
        assert path.is_file() and path.name.startswith("default.")
    assert Scenario.from_dir(default_scenario.net_file.parent) == default_scenario


@pytest.mark.sumo
def test_at_least_40_km_of_road_and_150_m_of_elevation_span(net):
    lengths = [e.getLength() for e in net.getEdges()]
    z = np.array([p[2] for e in net.getEdges() for p in e.getLanes()[0].getShape3D()])
    assert sum(lengths) >= 40_000
    assert z.max() - z.min() >= 150
    assert 20 <= len(lengths) <= 200  # moderate number of edges
    assert all(len(e.getLanes()) == 1 for e in net.getEdges())
    assert not net.getTrafficLights()


@pytest.mark.sumo
def test_route_classes_meet_their_geometry(default_scenario):
    g = pd.read_csv(default_scenario.geometry_csv).set_index("route")
    assert sorted(g["route_class"]) == sorted(ROUTE_CLASSES)
    highway, mountain = g.loc["highway"], g.loc["mountain_pass"]
    assert 5.0 <= highway["max_grade_pct"] <= 6.0
    assert 7.0 <= mountain["max_grade_pct"] <= 9.0 and -9.0 <= mountain["min_grade_pct"] <= -7.0
    assert 30.0 <= mountain["min_radius_m"] <= 60.0
    assert 30.0 <= g.loc["coupled", "min_radius_m"] <= 60.0


@pytest.mark.sumo
def test_coupled_road_has_the_papers_straight_stretches(default_scenario, edges):
    """Fig. 14 of Liu 2025: straight at 25-30, 50-54, 76-80, 100-106 s; here at the road's speed limit."""
    truth = pd.read_csv(default_scenario.truth_csv)
    road = truth[(truth["route"] == "coupled") & truth["edge_id"].str.startswith("coupled_")].drop_duplicates("s_m")
    speed = edges.loc[edges["road"] == "coupled", "speed_limit_mps"]
    assert speed.min() * 3.6 == pytest.approx(30)
    t = (road["s_m"] - road["s_m"].iloc[0]).to_numpy() / speed.min()
    straight = np.abs(road["curvature_1pm"].to_numpy()) < 1e-9
    change = np.flatnonzero(np.diff(straight.astype(int))) + 1
    intervals = [(t[a], t[b]) for a, b in zip(change[:-1], change[1:]) if straight[a] and t[b] - t[a] > 1.0]
    paper = [(25, 30), (50, 54), (76, 80), (100, 106)]
    assert np.array(intervals[:4]) == pytest.approx(np.array(paper), abs=1.5)


@pytest.mark.sumo
def test_highway_road_has_large_radii(edges):
    assert edges.loc[edges["road"] == "highway", "min_radius_m"].min() >= 500


@pytest.mark.sumo
def test_routes_share_edges(edges):
    routes_per_edge = edges.groupby("edge_id")["route"].nunique()
    assert routes_per_edge.max() >= 3


@pytest.mark.sumo
def test_loop_route_repeats_and_closes(default_scenario, net):
    root = ET.parse(default_scenario.route_file).getroot()
    routes = {r.get("id"): r for r in root.iter("route")}
    loop = routes["rolling"]
    assert int(loop.get("repeat")) >= 1
    ids = loop.get("edges").split()
    assert net.getEdge(ids[-1]).getToNode() == net.getEdge(ids[0]).getFromNode()
    assert default_scenario.loop_routes == ("rolling",)


@pytest.mark.sumo
def test_speed_limits_follow_curve_radius(edges):
    spec = NetworkSpec.default()
    curved = edges[np.isfinite(edges["min_radius_m"])]
    comfortable = np.sqrt(spec.lateral_accel_mps2 * curved["min_radius_m"])
    assert np.all(curved["speed_limit_mps"] <= comfortable + 1e-9)
    # about 30 km/h on 50 m radius, never above 80 km/h
    at_50 = edges[edges["min_radius_m"].between(49.9, 50.1)]
    assert at_50["speed_limit_mps"].max() * 3.6 == pytest.approx(30, abs=1.5)
    assert edges["speed_limit_mps"].max() * 3.6 <= 80 + 1e-9


@pytest.mark.sumo
def test_lane_positions_map_onto_the_designed_3d_line(net, truth):
    """Each lane vertex, at the lane position SUMO gives it, is the truth's point there."""
    for edge in net.getEdges():
        rows = truth[truth["edge_id"] == edge.getID()].drop_duplicates("edge_pos_m")
        lane = edge.getLanes()[0]
        shape = np.array(lane.getShape3D())
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(shape, axis=0), axis=1))])
        lane_pos = arc * lane.getLength() / arc[-1]
        for k, column in enumerate(("x_m", "y_m", "z_m")):
            design = np.interp(lane_pos, rows["edge_pos_m"], rows[column])
            assert np.abs(design - shape[:, k]).max() < 0.005, (edge.getID(), column)


@pytest.mark.sumo
def test_route_file_has_one_vtype_per_truck_with_mass_and_energy_params(default_scenario):
    root = ET.parse(default_scenario.route_file).getroot()
    fleet = read_fleet(default_scenario.route_file)
    vtypes = {v.get("id"): v for v in root.iter("vType")}
    assert len(fleet) == 48 and len(vtypes) == 48
    for entry in fleet.values():
        vt = vtypes[f"vt_{entry.truck_id}"]
        assert vt.get("carFollowModel") == "Krauss" and vt.get("vClass") == "truck"
        assert vt.get("emissionClass") == "Energy/unknown"
        assert float(vt.get("mass")) == pytest.approx(entry.truck.curb_mass_kg + entry.load_kg)
        assert float(vt.get("length")) == entry.truck.length_m
        params = {p.get("key"): p.get("value") for p in vt.findall("param")}
        # SUMO's ½·1.2041·A·c_w equals the class's ½·ρ·CdA
        drag = 1.2041 * float(params["frontSurfaceArea"]) * float(params["airDragCoefficient"])
        assert drag == pytest.approx(entry.truck.air_density_kgpm3 * entry.truck.drag_area_m2)
        assert float(params["radialDragCoefficient"]) == 0.0
        assert params["massgrade.route"] == entry.route
