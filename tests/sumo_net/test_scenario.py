"""Scenario build: determinism by seed, summary table, PNG views."""

import filecmp

import numpy as np
import pandas as pd
import pytest

from sumo_net.scenario import Scenario, build_scenario
from sumo_net.show import show_scenario
from sumo_net.summary import format_table, geometry_summary


@pytest.mark.sumo
def test_same_seed_gives_identical_files(default_scenario, scenario_seed, tmp_path):
    again = build_scenario(None, None, scenario_seed, tmp_path)
    first = default_scenario.net_file.parent
    names = sorted(p.name for p in first.iterdir())
    assert names == sorted(p.name for p in tmp_path.iterdir())
    match, mismatch, errors = filecmp.cmpfiles(first, tmp_path, names, shallow=False)
    assert mismatch == [] and errors == []
    assert again.routes == default_scenario.routes


@pytest.mark.sumo
def test_other_seed_changes_the_fleet_not_the_network(default_scenario, scenario_seed, tmp_path):
    other = build_scenario(None, None, scenario_seed + 1, tmp_path)
    assert other.net_file.read_bytes() == default_scenario.net_file.read_bytes()
    assert other.truth_csv.read_bytes() == default_scenario.truth_csv.read_bytes()
    assert other.route_file.read_bytes() != default_scenario.route_file.read_bytes()


@pytest.mark.sumo
def test_geometry_summary_matches_the_truth(default_scenario):
    summary = geometry_summary(default_scenario.net_file.parent).set_index("route")
    truth = pd.read_csv(default_scenario.truth_csv)
    for route, group in truth.groupby("route"):
        row = summary.loc[route]
        assert row["length_m"] == pytest.approx(group["s_m"].max())
        assert row["elevation_span_m"] == pytest.approx(group["z_m"].max() - group["z_m"].min())
        assert row["max_grade_pct"] == pytest.approx(group["grade_pct"].max())
        assert row["min_radius_m"] == pytest.approx(1 / np.abs(group["curvature_1pm"]).max())
        assert 0 < row["curve_share"] < 1
    text = format_table(summary.reset_index())
    assert "mountain_pass" in text and "length [km]" in text


@pytest.mark.sumo
def test_show_writes_a_png_per_route(default_scenario, tmp_path):
    pngs = show_scenario(default_scenario.net_file.parent, tmp_path / "png")
    assert [p.name for p in pngs] == ["default.overview.png"] + [f"default.{r}.png" for r in default_scenario.routes]
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_scenario_dir_errors_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="expected exactly one scenario"):
        Scenario.from_dir(tmp_path)
