"""``massgrade map`` pooled over several runs of one network."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from analysis.maps.maps import run_map
from analysis.maps.pooled import pooled_map
from analysis.rundir import SCENARIO_DIR, read_experiment, write_experiment
from runner.cli.main import main
from sumo_net.scenario import Scenario

pytestmark = pytest.mark.sumo
ESTIMATORS = ["imm_ckf", "ckf_kinematic"]


@pytest.fixture(scope="module")
def twin(tiny_run, tmp_path_factory):
    """A second run of the same trucks on the same network, under another run id."""
    other = tmp_path_factory.mktemp("twin") / "run"
    shutil.copytree(tiny_run, other, ignore=shutil.ignore_patterns("maps*"))
    record = read_experiment(other)
    write_experiment(other, {**record, "run_id": f"{record['run_id']}-twin"})
    return other


def test_the_same_samples_twice_double_the_counts_and_keep_the_errors(tiny_run, twin, tmp_path):
    single = run_map(tiny_run, estimators=ESTIMATORS, out_dir=tmp_path / "single")
    pooled = pooled_map([tiny_run, twin], estimators=ESTIMATORS, out_dir=tmp_path / "pooled")
    assert (single.edges["n_samples"] > 0).any()
    for part in ("edges", "route_edges", "segments"):
        one, two = getattr(single, part), getattr(pooled, part)
        np.testing.assert_array_equal(two["n_samples"], 2 * one["n_samples"])
        np.testing.assert_array_equal(two["n_trucks"], 2 * one["n_trucks"])  # the twin's trucks count apart
        errors = [c for c in one.columns if c.endswith(("_rmse_deg", "_bias_deg"))]
        assert errors
        pd.testing.assert_frame_equal(two[errors], one[errors], check_exact=False, rtol=1e-12, atol=1e-15)
    assert (tmp_path / "pooled" / "edgedata.xml").is_file() and pooled.pngs


def test_the_cli_maps_several_runs_and_names_what_is_wrong(tiny_run, twin, tmp_path, capsys):
    assert main(["map", str(tiny_run), str(twin), "--estimators", *ESTIMATORS, "--out", str(tmp_path / "m")]) == 0
    assert (tmp_path / "m" / "edges.csv").is_file()
    capsys.readouterr()
    assert main(["map", str(tiny_run), str(twin)]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["map", str(tiny_run), str(tiny_run), "--out", str(tmp_path / "x")]) == 2
    assert "count twice" in capsys.readouterr().err


def test_runs_of_another_network_are_refused(tiny_run, twin, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(twin, other)
    edges = Scenario.from_dir(other / SCENARIO_DIR).edges_csv
    edges.write_text(edges.read_text(encoding="utf-8").replace("\n", "\n ", 1), encoding="utf-8")
    write_experiment(other, {**read_experiment(other), "run_id": "other"})
    with pytest.raises(ValueError, match="another network"):
        pooled_map([tiny_run, other], estimators=ESTIMATORS, out_dir=tmp_path / "o")
