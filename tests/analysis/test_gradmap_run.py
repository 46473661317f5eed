"""``massgrade gradmap`` on a tiny real run (libsumo, netconvert): the files, the learned net in SUMO, bad input.

Four trucks for 60 s (tests/analysis/conftest.py ``tiny_run``), one pass per
segment: the map's truth column is recomputed from the scenario's truth
table, the learned ``.net.xml`` is read back and run by SUMO, its segment
slopes match the map, the edgeData file is loaded by SUMO's weights reader.
"""

from __future__ import annotations

import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from analysis.gradmap import GRADE_MAP_COLUMNS, SPREAD_COLUMN, RoadNetwork, read_grade_map, run_gradmap
from analysis.gradmap.curve import CURVE_COLUMNS
from analysis.gradmap.export import net_segment_slopes
from analysis.gradmap.network import mean_over
from analysis.rundir import SCENARIO_DIR
from runner.cli.main import main
from sumo_net.netbuild import sumo_binary
from sumo_net.scenario import Scenario

pytestmark = pytest.mark.sumo

ESTIMATOR = "imm_ckf"


@pytest.fixture(scope="module")
def tiny_gradmap(tiny_run, tmp_path_factory):
    return run_gradmap([tiny_run], ESTIMATOR, out_dir=tmp_path_factory.mktemp("gradmap"))


@pytest.fixture(scope="module")
def network(tiny_run) -> RoadNetwork:
    scenario = Scenario.from_dir(tiny_run / SCENARIO_DIR)
    return RoadNetwork.read(scenario.net_file, scenario.truth_csv, scenario.edges_csv, scenario.geometry_csv)


def test_the_map_file_has_the_issues_columns_and_the_designed_truth(tiny_gradmap, tiny_run):
    table = read_grade_map(tiny_gradmap.files[0])
    assert tiny_gradmap.files[0].name == "grade_map.parquet"
    assert tuple(pd.read_parquet(tiny_gradmap.files[0]).columns) == (*GRADE_MAP_COLUMNS, SPREAD_COLUMN)
    assert (table[SPREAD_COLUMN] >= 0).all() and (table[SPREAD_COLUMN] > 0).mean() > 0.9
    assert len(table) > 20 and table["edge"].nunique() >= 4
    assert (table["passes"] >= 1).all() and (table["trucks"] >= 1).all() and (table["trucks"] <= table["passes"]).all()
    assert (table["slope_std_deg"] > 0).all()
    truth = pd.read_csv(Scenario.from_dir(tiny_run / SCENARIO_DIR).truth_csv)
    checked = 0
    for edge, rows in table.groupby("edge"):
        samples = truth[truth["edge_id"] == edge]
        samples = samples[samples["route"] == samples["route"].iloc[0]].sort_values("edge_pos_m")
        expected = mean_over(samples["edge_pos_m"].to_numpy(), samples["slope_deg"].to_numpy(),
                             rows["segment_start_m"].to_numpy(), rows["segment_end_m"].to_numpy())
        np.testing.assert_allclose(rows["truth_slope_deg"], expected, atol=1e-9)
        checked += len(rows)
    assert checked == len(table)
    error = table["slope_deg"] - table["truth_slope_deg"]
    assert np.sqrt(np.mean(error**2)) < 1.0   # one pass of the IMM: a map, not noise


def test_the_curve_and_the_biases_are_written(tiny_gradmap):
    curve = pd.read_csv(tiny_gradmap.files[2])
    assert tuple(curve.columns) == CURVE_COLUMNS
    assert 1 in set(curve["passes"]) and "all" in set(curve["route_class"])
    assert (curve["rmse_ci_low"] <= curve["rmse_deg"]).all() and (curve["rmse_deg"] <= curve["rmse_ci_high"]).all()
    biases = pd.read_csv(tiny_gradmap.files[1])
    assert list(biases.columns) == ["trip", "bias_deg", "bias_std_deg", "passes"] and len(biases) == 4
    assert (tiny_gradmap.files[3]).stat().st_size > 10_000   # passes.png


def test_the_learned_nets_slopes_match_the_map_and_sumo_runs_it(tiny_gradmap, network):
    net_file = next(p for p in tiny_gradmap.files if p.name == "grade_map.net.xml")
    slopes = np.degrees(net_segment_slopes(net_file, network))
    table = tiny_gradmap.grade_map
    rows = network.segment_index(table["edge"].to_numpy(), table["segment_start_m"].to_numpy() + 1e-6)
    difference = slopes[rows] - table["slope_deg"].to_numpy()
    assert np.all(np.isfinite(difference))
    assert np.sqrt(np.mean(difference**2)) < 0.03
    assert np.max(np.abs(difference)) < 0.3
    accuracy = tiny_gradmap.learned.set_index("route_class")
    assert accuracy.loc["all", "net_vs_map_rmse_deg"] == pytest.approx(np.sqrt(np.mean(difference**2)), rel=1e-6)
    config = next(p for p in tiny_gradmap.files if p.name == "grade_map.sumocfg")
    ran = subprocess.run([str(sumo_binary("sumo")), "-c", str(config), "--end", "30", "--no-step-log"],
                         capture_output=True, text=True, timeout=120)
    assert ran.returncode == 0, ran.stderr
    assert "Error" not in ran.stderr + ran.stdout


def test_sumo_loads_the_edgedata_of_the_learned_grade(tiny_gradmap, tiny_run):
    edgedata = next(p for p in tiny_gradmap.files if p.name == "grade_map_edgedata.xml")
    edges = ET.parse(edgedata).getroot().find("interval").findall("edge")
    table = tiny_gradmap.grade_map
    assert {e.get("id") for e in edges} == set(table["edge"])
    first = edges[0]
    rows = table[table["edge"] == first.get("id")]
    weights = rows["segment_end_m"] - rows["segment_start_m"]
    assert float(first.get("gradmap_slope_deg")) == pytest.approx(np.average(rows["slope_deg"], weights=weights))
    net = Scenario.from_dir(tiny_run / SCENARIO_DIR).net_file
    loaded = subprocess.run([str(sumo_binary("sumo")), "-n", str(net), "--weight-files", str(edgedata),
                             "--weight-attribute", "gradmap_slope_std_deg", "--end", "1", "--no-step-log"],
                            capture_output=True, text=True, timeout=60)
    assert loaded.returncode == 0, loaded.stderr


def test_the_command_defaults_to_the_runs_gradmap_folder(tiny_run, tmp_path, capsys):
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(tiny_run, run)
    assert main(["gradmap", str(run), "--estimator", ESTIMATOR, "--segment-m", "100"]) == 0
    out = capsys.readouterr().out
    assert f"grade map from {ESTIMATOR}" in out
    written = read_grade_map(run / "gradmap" / "grade_map.parquet")
    assert (written["segment_end_m"] - written["segment_start_m"]).median() == pytest.approx(100.0)


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_a_run_without_slope_estimates_is_refused_naming_what_it_has(hand_made_run, capsys):
    assert main(["gradmap", str(hand_made_run)]) == 2
    line = _one_error_line(capsys)
    assert str(hand_made_run) in line and "no slope estimates with a variance" in line
    assert "m1" in line and "s1" in line   # its estimators


def test_an_unknown_estimator_is_refused_listing_the_slope_estimators(tiny_run, tmp_path, capsys):
    assert main(["gradmap", str(tiny_run), "--estimator", "nope", "--out", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    assert "unknown estimator 'nope'" in line and "imm_ckf" in line and "ckf_kinematic" in line
    assert "mffrls," not in line   # a mass estimator is not offered


def test_a_segment_length_of_zero_is_refused(tiny_run, tmp_path, capsys):
    assert main(["gradmap", str(tiny_run), "--segment-m", "0", "--out", str(tmp_path)]) == 2
    assert "--segment-m 0.0: the segment length must be a number > 0" in _one_error_line(capsys)
    assert not any(tmp_path.iterdir())


def test_a_directory_that_is_not_a_run_is_refused(tmp_path, capsys):
    assert main(["gradmap", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    assert f"{tmp_path / 'experiment.json'}: not found" in line and "massgrade run directory" in line


def test_a_run_given_twice_is_refused(tiny_run, tmp_path, capsys):
    assert main(["gradmap", str(tiny_run), str(tiny_run), "--out", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    assert "given more than once" in line and "their passes would count twice" in line
