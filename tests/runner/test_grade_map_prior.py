"""``[estimation] grade_map``: the map under each truck reaches the frame, the record and the map-aided kinds.

Real runs (libsumo, netconvert): a short run builds the default network; a
grade map of its designed truth (std 0.1°) is written; the same experiment
with the map records ``sensor.map_grade_rad`` following the true slope, the
map-aided slope filter follows the map, and without a map the map columns
are NaN.  Bad input: a missing map file, a map of edges the network
lacks (one line each, exit code 2).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.gradmap import RoadNetwork, write_grade_map
from analysis.rundir import SCENARIO_DIR, read_steps, step_columns
from runner.cli.main import main
from runner.sim.grade_lookup import GradeMapLookup
from sumo_net.scenario import Scenario

pytestmark = pytest.mark.sumo

EXPERIMENT = """name = "mapped"
seed = 4
[run]
duration_s = 40.0
report = false
[fleet]
n_trucks = 3
routes = {{ rolling = 2, highway = 1 }}
[scoring]
warmup_s = 5.0
converged_window_s = 5.0
[[estimators]]
name = "imm"
kind = "imm_ckf_map"
preset = "tuned"
mass_source = "true"
[[estimators]]
name = "mass_map"
kind = "mffrls_map_grade"
{estimation}
"""


def write_experiment(folder: Path, name: str, estimation: str = "") -> Path:
    path = folder / f"{name}.toml"
    path.write_text(EXPERIMENT.format(estimation=estimation))
    return path


def truth_map(run_dir: Path, path: Path, edges: list[str] | None = None) -> Path:
    """A grade map of the run's designed truth per 50 m segment, std 0.1°, on ``edges`` (default all)."""
    scenario = Scenario.from_dir(run_dir / SCENARIO_DIR)
    segments = RoadNetwork.read(scenario.net_file, scenario.truth_csv).segments
    segments = segments[np.isfinite(segments["truth_slope_deg"])]
    table = pd.DataFrame({"edge": segments["edge"], "segment_start_m": segments["segment_start_m"],
                          "segment_end_m": segments["segment_end_m"], "slope_deg": segments["truth_slope_deg"],
                          "slope_std_deg": 0.1, "passes": 1, "trucks": 1,
                          "truth_slope_deg": segments["truth_slope_deg"]})
    if edges is not None:
        table = pd.DataFrame({**{c: [table[c].iloc[0]] * len(edges) for c in table.columns}, "edge": edges})
    return write_grade_map(table.reset_index(drop=True), path)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(run without a map, run with the map of the first run's truth, the map's path)."""
    folder = tmp_path_factory.mktemp("grade_map_prior")
    plain = folder / "plain"
    assert main(["run", str(write_experiment(folder, "plain")), "--out", str(plain), "--quiet"]) == 0
    grade_map = truth_map(plain, folder / "truth_map.parquet")
    mapped = folder / "mapped"
    experiment = write_experiment(folder, "mapped", f'[estimation]\ngrade_map = "{grade_map.name}"')
    assert main(["run", str(experiment), "--out", str(mapped), "--quiet"]) == 0
    return plain, mapped, grade_map


def test_without_a_map_the_map_columns_are_nan(runs):
    plain, mapped, _ = runs
    columns = ["sensor.map_grade_rad", "sensor.map_grade_std_rad"]
    assert set(columns) <= set(step_columns(plain)) and set(columns) <= set(step_columns(mapped))
    steps = read_steps(plain, columns)
    assert len(steps) > 1000 and steps.isna().all().all()


def test_the_recorded_map_grade_follows_the_true_slope(runs):
    _, mapped, _ = runs
    steps = read_steps(mapped, ["t_s", "true.slope_rad", "sensor.map_grade_rad", "sensor.map_grade_std_rad"])
    on_map = np.isfinite(steps["sensor.map_grade_rad"])
    assert on_map.mean() > 0.9
    error = np.degrees(steps["sensor.map_grade_rad"] - steps["true.slope_rad"])[on_map]
    assert np.median(np.abs(error)) < 0.2   # a 50 m mean of the slope against the chord under the truck
    np.testing.assert_allclose(steps["sensor.map_grade_std_rad"][on_map], np.radians(0.1))


def test_the_map_aided_filter_follows_the_map(runs):
    """The same trucks and noise: with the map of the truth the IMM's slope error is below half that without."""
    plain, mapped, _ = runs
    rmse = {}
    for name, run in (("plain", plain), ("mapped", mapped)):
        steps = read_steps(run, ["t_s", "truck_id", "true.slope_rad", "imm.slope_rad"])
        late = steps["t_s"] - steps.groupby("truck_id", observed=True)["t_s"].transform("min") > 10.0
        error = (steps["imm.slope_rad"] - steps["true.slope_rad"])[late]
        assert len(error) > 500
        rmse[name] = float(np.degrees(np.sqrt(np.mean(error**2))))
    assert rmse["mapped"] < 0.5 * rmse["plain"]


REPLAYED = """[[estimators]]
name = "imm_with_map"
kind = "imm_ckf_map"
preset = "tuned"
mass_source = "true"
[[estimators]]
name = "mass_with_map"
kind = "mffrls_map_grade"
"""


def test_a_replay_with_the_map_equals_the_run_with_it_and_pairs_in_compare(runs, tmp_path, capsys):
    """Estimators do not steer SUMO: the run without the map replayed with it gives the mapped run's estimates
    bit for bit, and ``massgrade compare`` pairs it with the run truck by truck."""
    plain, mapped, grade_map = runs
    estimators = tmp_path / "replayed.toml"
    estimators.write_text(REPLAYED)
    out = tmp_path / "replay"
    assert main(["replay", str(plain), "--estimators", str(estimators), "--grade-map", str(grade_map),
                 "--out", str(out)]) == 0
    replayed = read_steps(out, ["imm_with_map.slope_rad", "mass_with_map.mass_kg", "sensor.map_grade_rad"])
    recorded = read_steps(mapped, ["imm.slope_rad", "mass_map.mass_kg", "sensor.map_grade_rad"])
    assert len(replayed) == len(recorded) > 1000
    np.testing.assert_array_equal(replayed["sensor.map_grade_rad"], recorded["sensor.map_grade_rad"])
    np.testing.assert_array_equal(replayed["imm_with_map.slope_rad"], recorded["imm.slope_rad"])
    np.testing.assert_array_equal(replayed["mass_with_map.mass_kg"], recorded["mass_map.mass_kg"])
    capsys.readouterr()
    assert main(["compare", str(plain), str(out), "--estimator", "imm", "imm_with_map", "--quantity", "slope",
                 "--out", str(tmp_path / "compare")]) == 0
    text = capsys.readouterr().out
    assert "imm_with_map" in text and "3 trucks" in text.replace("trips", "trucks")


def test_a_missing_map_file_is_refused_in_one_line(tmp_path, capsys):
    experiment = write_experiment(tmp_path, "missing", '[estimation]\ngrade_map = "nowhere.parquet"')
    assert main(["run", str(experiment), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"massgrade: error: {experiment}: [estimation] grade_map = 'nowhere.parquet': "
                   f"grade map not found: {tmp_path / 'nowhere.parquet'}"]


def test_a_map_of_edges_not_in_the_network_is_refused_naming_them_and_what_exists(runs, tmp_path, capsys):
    plain, _, _ = runs
    foreign = truth_map(plain, tmp_path / "foreign.parquet", edges=["elsewhere_1", "elsewhere_2"])
    experiment = write_experiment(tmp_path, "foreign", f'[estimation]\ngrade_map = "{foreign.name}"')
    assert main(["run", str(experiment), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "edge(s) elsewhere_1, elsewhere_2 not in the network" in err[0] and "its edges: " in err[0]
    assert "loop_0" in err[0] or "highway_0" in err[0] or "access" in err[0]


def test_the_lookup_places_the_truck_centre_and_leaves_gaps_nan():
    table = pd.DataFrame({"edge": ["e", "e", "f"], "segment_start_m": [0.0, 100.0, 0.0],
                          "segment_end_m": [50.0, 150.0, 80.0], "slope_deg": [1.0, 2.0, 3.0],
                          "slope_std_deg": [0.1, 0.2, 0.3], "passes": 1, "trucks": 1, "truth_slope_deg": np.nan,
                          "slope_spread_deg": 0.05})
    lookup = GradeMapLookup(table, "test")
    names = ["f", "e", "g"]
    active = np.array([True, True, True, True, True, False])
    code = np.array([1, 1, 1, 0, 2, 0])
    front = np.array([30.0, 80.0, 130.0, 200.0, 10.0, 10.0])
    grade, std = lookup.read_slopes(active, code, names, front, np.full(6, 10.0))
    # centres 20 (before e's first centre 25: its slope), 70 (a gap), 120 (between the centres 25 and 125:
    # 1 + 95/100), 190 on f (beyond its end), g (no map); the std with the spread in quadrature
    np.testing.assert_allclose(np.degrees(grade), [1.0, np.nan, 1.95, np.nan, np.nan, np.nan])
    np.testing.assert_allclose(np.degrees(std), [np.hypot(0.1, 0.05), np.nan, np.hypot(0.2, 0.05), np.nan, np.nan,
                                                 np.nan])
