"""Users' own networks: truth from 3D lane shapes; flat nets and bad routes are refused."""

import numpy as np
import pandas as pd
import pytest

from sumo_net.netbuild import run_netconvert
from sumo_net.user_net import load_user_network

RADIUS, GRADE = 100.0, 0.05


def _user_net(tmp_path, with_z: bool):
    """Two edges on a circle of radius 100 m climbing at 5 %, built by netconvert with its defaults."""
    phi = np.linspace(0, np.pi / 2, 80)
    s = RADIUS * phi
    x, y, z = RADIUS * np.sin(phi), RADIUS * (1 - np.cos(phi)), GRADE * s * with_z
    mid = len(phi) // 2

    def shape(a, b):
        return " ".join(f"{x[i]:.4f},{y[i]:.4f},{z[i]:.4f}" for i in range(a, b))

    (tmp_path / "u.nod.xml").write_text(
        f'<nodes><node id="A" x="{x[0]}" y="{y[0]}" z="{z[0]}"/><node id="B" x="{x[mid]}" y="{y[mid]}" z="{z[mid]}"/>'
        f'<node id="C" x="{x[-1]}" y="{y[-1]}" z="{z[-1]}"/></nodes>'
    )
    (tmp_path / "u.edg.xml").write_text(
        f'<edges><edge id="ab" from="A" to="B" numLanes="1" spreadType="center" shape="{shape(0, mid + 1)}"/>'
        f'<edge id="bc" from="B" to="C" numLanes="1" spreadType="center" shape="{shape(mid, len(phi))}"/></edges>'
    )
    return run_netconvert(tmp_path / "u.nod.xml", tmp_path / "u.edg.xml", tmp_path / "u.net.xml")


@pytest.mark.sumo
def test_truth_of_a_user_net_is_its_grade_and_radius(tmp_path):
    net = _user_net(tmp_path, with_z=True)
    result = load_user_network(net, {"bend": ["ab", "bc"]}, out_dir=tmp_path / "truth")
    inner = result.truth[result.truth["s_m"].between(5, result.truth["s_m"].max() - 5)]
    assert inner["grade_pct"].to_numpy() == pytest.approx(100 * GRADE, abs=0.01)
    # netconvert's own junction at B shortens the lanes there: a few % off right at the joint
    assert np.median(inner["curvature_1pm"]) == pytest.approx(1 / RADIUS, rel=0.005)
    assert inner["curvature_1pm"].to_numpy() == pytest.approx(1 / RADIUS, rel=0.05)
    assert np.diff(result.truth["s_m"]).max() <= 2.0 + 1e-9
    assert result.geometry.loc[0, "min_radius_m"] == pytest.approx(RADIUS, rel=0.05)
    assert list(result.edges["edge_id"]) == ["ab", "bc"]
    written = pd.read_csv(tmp_path / "truth" / "u.truth.csv")
    assert len(written) == len(result.truth)


@pytest.mark.sumo
def test_user_truth_of_the_default_net_matches_its_design(default_scenario):
    design = pd.read_csv(default_scenario.truth_csv)
    route = design[design["route"] == "mountain_pass"]
    edges = list(dict.fromkeys(route["edge_id"]))
    user = load_user_network(default_scenario.net_file, {"mountain_pass": edges}).truth
    assert user["s_m"].max() == pytest.approx(route["s_m"].max(), abs=1.0)
    slope = np.interp(route["s_m"], user["s_m"], user["slope_deg"])
    assert np.abs(slope - route["slope_deg"]).max() < 0.1
    assert np.abs(np.interp(route["s_m"], user["s_m"], user["z_m"]) - route["z_m"]).max() < 0.05


@pytest.mark.sumo
def test_net_without_elevation_says_how_to_add_it(tmp_path):
    net = _user_net(tmp_path, with_z=False)
    with pytest.raises(ValueError, match=r"u.net.xml: the network has no elevation.*--heightmap.geotiffs"):
        load_user_network(net, {"bend": ["ab", "bc"]})


@pytest.mark.sumo
def test_bad_routes_and_missing_files(tmp_path):
    net = _user_net(tmp_path, with_z=True)
    with pytest.raises(ValueError, match="route 'r': unknown edge 'zz'"):
        load_user_network(net, {"r": ["ab", "zz"]})
    with pytest.raises(ValueError, match="route 'r': edge 'bc' does not lead to edge 'ab'"):
        load_user_network(net, {"r": ["bc", "ab"]})
    with pytest.raises(FileNotFoundError, match="missing.net.xml"):
        load_user_network(tmp_path / "missing.net.xml", {"r": ["ab"]})
