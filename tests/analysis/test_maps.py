"""analysis.maps.maps on a tiny real run (netconvert + libsumo): tables, SUMO edgeData, PNGs, bad input.

Four trucks for 60 s (tests/analysis/conftest.py).  The per-edge RMSE is
recomputed here from the raw step files; the edgeData file is parsed back
and loaded by SUMO's own weights reader; the true slope integrated along
each route reproduces the designed altitude.  Read in groups of one truck,
the run maps to the same tables; a route without trucks maps to empty figures.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import xml.etree.ElementTree as ET

import matplotlib.image
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from analysis.maps.edgedata import attribute_name
from analysis.maps.elevation import segment_altitude, segment_slope_bands
from analysis.maps.along import distance_profile
from analysis.maps.maps import run_map, select_routes, write_maps
from analysis.metrics.registry import metrics_of
from analysis.maps.network_plot import NetworkShapes
from analysis.rundir import (
    CHECKPOINT_DIR, CHUNK_GLOB, EXPERIMENT_FILE, MANIFEST_FILE, SCENARIO_DIR, STEPS_DIR, chunk_index,
    read_experiment, read_manifest, read_steps, read_trucks, write_chunk, write_manifest, write_trucks,
)
from analysis.metrics.samples import read_scored
from analysis.maps.segments import station_m, truck_bin_means
from runner.cli.main import main
from sumo_net.netbuild import sumo_binary
from sumo_net.scenario import Scenario

ESTIMATORS = ["imm_ckf", "ckf_dynamic", "mffrls"]


@pytest.fixture(scope="session")
def tiny_map(tiny_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("maps_out")
    return run_map(tiny_run, estimators=ESTIMATORS, out_dir=out)


def _raw_scored(tiny_run) -> pd.DataFrame:
    """The scored steps recomputed from the step files: after each truck's warm-up, with its route."""
    warmup = read_experiment(tiny_run)["scoring"]["warmup_s"]
    raw = read_steps(tiny_run, ["t_s", "truck_id", "edge", "true.slope_rad", "imm_ckf.slope_rad"])
    trucks = read_trucks(tiny_run).set_index("truck_id")
    raw["route"] = raw["truck_id"].astype(str).map(trucks["route"])
    raw["edge"] = raw["edge"].astype(str)
    return raw[raw["t_s"] - raw.groupby("truck_id", observed=True)["t_s"].transform("min") >= warmup]


def test_distance_profile_is_quantiles_over_trucks_of_each_trucks_bin_mean():
    # bin 0: eleven trucks with mean errors 1..11 (each the mean of k − 1 and k + 1), quantile at position p·10 of
    # the sorted means; bin 2: one truck with a single 5; a NaN station is left out
    means = np.arange(1.0, 12.0)
    s = np.concatenate([np.full(22, 10.0), [120.0], [np.nan]])
    error = np.concatenate([np.repeat(means, 2) + np.tile([-1.0, 1.0], 11), [5.0], [100.0]])
    ids = np.concatenate([np.repeat([f"t{k:02d}" for k in range(11)], 2), ["t00"], ["t01"]])
    profile = distance_profile([truck_bin_means(s, error, ids, 50.0)], bin_m=50.0)
    assert profile["s_mid_m"].tolist() == [25.0, 125.0]
    assert profile["n_samples"].tolist() == [22, 1] and profile["n_trucks"].tolist() == [11, 1]
    assert profile.loc[0, ["q10", "q50", "q90"]].tolist() == pytest.approx(np.quantile(means, [0.1, 0.5, 0.9]))
    assert profile.loc[0, ["q10", "q50", "q90"]].tolist() == pytest.approx([2.0, 6.0, 10.0])
    assert profile.loc[1, ["q10", "q50", "q90"]].tolist() == pytest.approx([5.0, 5.0, 5.0])
    with pytest.raises(ValueError, match=r"length_m = 0\.0 must be > 0"):
        truck_bin_means(s, error, ids, 0.0)


def test_unknown_route_is_named_with_the_routes_there_are():
    assert select_routes(["r1", "r2", "r3"], ["r3", "r1"], "x.edges.csv") == ["r1", "r3"]
    with pytest.raises(ValueError, match=r"x.edges.csv: unknown route\(s\) 'r9'; the scenario has: r1, r2"):
        select_routes(["r1", "r2"], ["r9"], "x.edges.csv")


def test_the_detail_window_holds_the_densest_road():
    # a 10 km straight road and a 1 km zig-zag of 20 legs 200 m long around x = 6–7 km
    zigzag = np.column_stack([np.linspace(6000.0, 7000.0, 21), np.tile([0.0, 200.0], 11)[:21]])
    shapes = NetworkShapes({"road": np.array([[0.0, 0.0], [10_000.0, 0.0]]), "pass": zigzag})
    x0, x1, y0, y1 = shapes.densest_window(1000.0)
    assert (x1 - x0, y0, y1) == (1000.0, 0.0, 200.0)
    assert 5990.0 <= x0 <= 6010.0  # starts where the zig-zag does (to the 10 m resampling)
    assert shapes.aspect == pytest.approx(10_000.0 / 200.0)


@pytest.mark.sumo
def test_map_writes_tables_edgedata_and_pngs_of_the_expected_size(tiny_run, tiny_map):
    routes = Scenario.from_dir(tiny_run / SCENARIO_DIR).routes
    names = [p.name for p in tiny_map.files]
    assert names[:4] == ["edges.csv", "route_edges.csv", "segments.csv", "edgedata.xml"]
    assert names[4:8] == ["network_slope_rmse.png", "network_slope_rmse_detail.png", "network_slope_rmse_imm_ckf.png",
                          "network_slope_rmse_ckf_dynamic.png"]
    assert names[8:] == [f"{kind}_{r}.png" for r in routes for kind in ("elevation", "along")]
    assert tiny_map.pngs == tiny_map.files[4:]
    for table, path in zip((tiny_map.edges, tiny_map.route_edges, tiny_map.segments), tiny_map.files):
        pd.testing.assert_frame_equal(pd.read_csv(path), table, check_dtype=False, rtol=1e-9)
    two_panels, detail, one_panel = (matplotlib.image.imread(p) for p in tiny_map.files[4:7])
    # the default network is much wider than high: two panels per row, 8 in each (+ colour bar) at 100 dpi;
    # its detail is about as wide as high: the two slope estimators side by side, 5.5 in each
    assert two_panels.shape[1] == 1750 and one_panel.shape[1] == 1350 and two_panels.shape[2] == 4
    assert detail.shape[1] == 1250
    for png in tiny_map.files[8:]:
        image = matplotlib.image.imread(png)
        assert image.shape[:2] in ((1000, 1300), (850, 1300))


@pytest.mark.sumo
def test_network_edge_rmse_equals_a_recomputation_from_the_raw_steps(tiny_run, tiny_map):
    raw = _raw_scored(tiny_run)
    table = tiny_map.edges.set_index("edge_id")
    mapped = raw[raw["edge"].isin(table.index)]
    assert table["n_samples"].sum() == len(mapped) > 0
    for edge, group in mapped.groupby("edge"):
        e = np.degrees(group["imm_ckf.slope_rad"].to_numpy() - group["true.slope_rad"].to_numpy())
        assert table.loc[edge, "n_samples"] == len(group)
        assert table.loc[edge, "n_trucks"] == group["truck_id"].nunique()
        assert table.loc[edge, "imm_ckf.slope_rmse_deg"] == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-9)
        per_truck = pd.Series(np.abs(e)).groupby(group["truck_id"].astype(str).to_numpy()).quantile(0.95)
        assert table.loc[edge, "imm_ckf.slope_median_truck_p95_deg"] == pytest.approx(np.median(per_truck), rel=1e-9)
    shared = table.loc["access_a_0", "routes"].split(";")
    assert len(shared) > 1  # the default network's routes share their access road: one row for it


@pytest.mark.sumo
def test_segment_rmse_squared_weighted_by_samples_is_the_routes_pooled_one(tiny_run, tiny_map):
    raw = _raw_scored(tiny_run)
    segments = tiny_map.segments
    assert (segments["s_end_m"] - segments["s_start_m"] == 50.0).all()
    for route, group in segments.groupby("route"):
        on_route = tiny_map.route_edges[tiny_map.route_edges["route"] == route]
        samples = raw[(raw["route"] == route) & raw["edge"].isin(on_route["edge_id"])]
        e = np.degrees(samples["imm_ckf.slope_rad"].to_numpy() - samples["true.slope_rad"].to_numpy())
        assert group["n_samples"].sum() == len(samples)
        weighted = np.sum(group["n_samples"] * group["imm_ckf.slope_rmse_deg"] ** 2)
        assert weighted == pytest.approx(len(e) * np.mean(e**2), rel=1e-9)


@pytest.mark.sumo
def test_edgedata_has_every_metric_of_every_estimator_equal_to_edges_csv(tiny_run, tiny_map):
    root = ET.parse(tiny_map.files[3]).getroot()
    assert root.tag == "meandata"
    (interval,) = root.findall("interval")
    manifest = read_manifest(tiny_run)
    assert float(interval.get("begin")) == 0.0 and float(interval.get("end")) == manifest["last_t_s"]
    assert interval.get("id") == read_experiment(tiny_run)["run_id"]
    table = tiny_map.edges.set_index("edge_id")
    driven = table[table["n_samples"] > 0]
    edges = {e.get("id"): e.attrib for e in interval.findall("edge")}
    assert sorted(edges) == sorted(driven.index)
    expected = ["n_samples", "n_trucks"] + [f"{v}.{q}_{m}_{u}" for v, q, u in
                                            (("imm_ckf", "slope", "deg"), ("ckf_dynamic", "slope", "deg"),
                                             ("mffrls", "mass", "pct")) for m in ("rmse", "bias", "median_truck_p95")]
    for edge_id, attributes in edges.items():
        assert float(attributes["sampledSeconds"]) == pytest.approx(0.1 * driven.loc[edge_id, "n_samples"])
        for column in expected:
            assert float(attributes[attribute_name(column)]) == pytest.approx(driven.loc[edge_id, column], rel=1e-9)
    assert attribute_name("imm_ckf.slope_rmse_deg") == "imm_ckf_slope_rmse_deg"


def _sumo_loads_weights(net, edgedata, attribute) -> subprocess.CompletedProcess:
    return subprocess.run([str(sumo_binary("sumo")), "-n", str(net), "--weight-files", str(edgedata),
                           "--weight-attribute", attribute, "--end", "1", "--no-step-log"],
                          capture_output=True, text=True, timeout=60)


@pytest.mark.sumo
def test_sumo_reads_the_edgedata_and_rejects_a_broken_copy(tiny_run, tiny_map, tmp_path):
    net = Scenario.from_dir(tiny_run / SCENARIO_DIR).net_file
    for attribute in ("imm_ckf_slope_rmse_deg", "mffrls_mass_bias_pct", "n_samples"):
        loaded = _sumo_loads_weights(net, tiny_map.files[3], attribute)
        assert loaded.returncode == 0, loaded.stderr
        assert "Error" not in loaded.stderr + loaded.stdout
    broken = tmp_path / "broken.xml"
    broken.write_text(tiny_map.files[3].read_text().replace('<edge id="', '<edge id="no_such_', 1))
    rejected = _sumo_loads_weights(net, broken, "imm_ckf_slope_rmse_deg")
    assert rejected.returncode != 0 and "unknown edge 'no_such_" in rejected.stderr


@pytest.mark.sumo
def test_stations_put_the_trucks_back_where_sumo_drove_them(tiny_run):
    scored = read_scored(tiny_run, ["edge", "lane_pos_m", "x_m", "y_m"], ["imm_ckf"])
    truth = pd.read_csv(Scenario.from_dir(tiny_run / SCENARIO_DIR).truth_csv)
    s = station_m(scored.steps, truth)
    assert np.isfinite(s).all()
    for route, rows in scored.steps.groupby("route").indices.items():
        designed = truth[truth["route"] == route].drop_duplicates("s_m")
        x = np.interp(s[rows], designed["s_m"], designed["x_m"])
        y = np.interp(s[rows], designed["s_m"], designed["y_m"])
        distance = np.hypot(x - scored.steps["x_m"].to_numpy()[rows], y - scored.steps["y_m"].to_numpy()[rows])
        assert distance.max() < 3.0, route  # within the lane's offset from the designed centre line


@pytest.mark.sumo
def test_scored_samples_name_a_column_the_run_did_not_record(tiny_run):
    with pytest.raises(ValueError, match=r"step column\(s\) true.tyre_temperature not recorded"):
        read_scored(tiny_run, ["true.tyre_temperature"])


@pytest.mark.sumo
def test_the_true_slope_integrated_per_segment_reproduces_the_designed_altitude(tiny_run):
    scored = read_scored(tiny_run, ["edge", "lane_pos_m"], ["imm_ckf"])
    truth = pd.read_csv(Scenario.from_dir(tiny_run / SCENARIO_DIR).truth_csv)
    s = station_m(scored.steps, truth)
    checked = 0
    for route, rows in scored.steps.groupby("route").indices.items():
        designed = truth[truth["route"] == route].drop_duplicates("s_m")
        route_steps = scored.steps.iloc[rows]
        per_truck = truck_bin_means(s[rows], route_steps["true.slope_rad"].to_numpy(),
                                    route_steps["truck_id"].to_numpy(), 50.0)
        bands = segment_slope_bands([per_truck], 50.0)
        s_hat, z_hat = segment_altitude(bands["segment"].to_numpy(), bands["q50"].to_numpy(), 50.0,
                                        designed["s_m"].to_numpy(), designed["z_m"].to_numpy())
        finite = np.isfinite(z_hat)
        error = z_hat[finite] - np.interp(s_hat[finite], designed["s_m"], designed["z_m"])
        assert np.abs(error).max() < 0.3, route  # SUMO's chord slope over a few hundred metres
        checked += finite.sum()
    assert checked > 20


@pytest.mark.sumo
def test_bias_map_and_mass_map(tiny_run, tmp_path):
    written = write_maps(tiny_run, tmp_path, ["mffrls"], metric="bias", quantity="mass", per_estimator=True)
    assert [p.name for p in written] == ["network_mass_bias.png", "network_mass_bias_detail.png",
                                         "network_mass_bias_mffrls.png"] + \
        [f"along_{r}.png" for r in Scenario.from_dir(tiny_run / SCENARIO_DIR).routes]
    counts = write_maps(tiny_run, tmp_path, metric="n_trucks", per_estimator=True)  # a count: one panel, no copies
    assert [p.name for p in counts[:2]] == ["network_slope_n_trucks.png", "network_slope_n_trucks_detail.png"]
    assert not list(tmp_path.glob("network_slope_n_trucks_imm_ckf*.png"))
    # the report's: no copy per estimator
    named = write_maps(tiny_run, tmp_path, ["imm_ckf"], metric="median_truck_p95")
    assert [p.name for p in named[:2]] == ["network_slope_median_truck_p95.png",
                                           "network_slope_median_truck_p95_detail.png"]
    assert named[2].name.startswith("elevation_")


@pytest.mark.sumo
def test_bad_input_names_what_is_available(tiny_run, tmp_path):
    with pytest.raises(ValueError, match=r"unknown metric 'mae' for map; available: " + ", ".join(metrics_of("map"))):
        run_map(tiny_run, out_dir=tmp_path, metric="mae")
    with pytest.raises(ValueError, match=r"unknown estimator\(s\) 'kalman'; the run has: ffrls, mffrls"):
        run_map(tiny_run, estimators=["kalman"], out_dir=tmp_path)
    with pytest.raises(ValueError, match=r"unknown route\(s\) 'alps'; the scenario has: highway"):
        run_map(tiny_run, routes=["alps"], out_dir=tmp_path)
    with pytest.raises(ValueError, match="none of the estimators imm_ckf estimates mass"):
        run_map(tiny_run, estimators=["imm_ckf"], out_dir=tmp_path, quantity="mass")
    with pytest.raises(ValueError, match="quantity = 'speed'"):
        run_map(tiny_run, out_dir=tmp_path, quantity="speed")
    with pytest.raises(ValueError, match=r"^bin_m \(--bin-m\) = 0.0 must be a length > 0"):
        run_map(tiny_run, out_dir=tmp_path, bin_m=0.0)
    with pytest.raises(ValueError, match=r"^segment_m \(--segment-m\) = nan must be a length > 0"):
        run_map(tiny_run, out_dir=tmp_path, segment_m=float("nan"))
    with pytest.raises(FileNotFoundError, match=f"nowhere/{MANIFEST_FILE}: not found"):
        run_map(tmp_path / "nowhere")
    empty = tmp_path / "empty_run"
    empty.mkdir()
    shutil.copy(tiny_run / EXPERIMENT_FILE, empty)
    write_manifest(empty, "running", [], 0, None, record_every=1, step_s=0.1)
    with pytest.raises(ValueError, match=rf"{MANIFEST_FILE}: no recorded step chunks \(status 'running'\)"):
        run_map(empty)
    assert not (tiny_run / "maps").exists()


@pytest.mark.sumo
def test_cli_map_prints_the_edge_table_and_exits_2_on_bad_input(tiny_run, tmp_path, capsys):
    args = ["map", str(tiny_run), "--route", "highway", "--estimator", "imm_ckf", "--metric", "median_truck_p95",
            "--segment-m", "25", "--out", str(tmp_path)]
    assert main(args) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "slope RMSE [deg] per network edge, per estimator:"
    assert printed[1].split() == ["edge_id", "routes", "n_samples", "n_trucks", "mean_abs_grade_pct", "min_radius_m",
                                  "imm_ckf"]
    assert any(line.split()[0] == "access_a_0" for line in printed[2:])
    assert (tmp_path / "network_slope_median_truck_p95_imm_ckf.png").is_file()
    assert (pd.read_csv(tmp_path / "segments.csv").eval("s_end_m - s_start_m") == 25.0).all()
    assert main(["map", str(tiny_run), "--metric", "mae", "--out", str(tmp_path)]) == 2
    assert "unknown metric 'mae' for map; available: rmse, bias, median_truck_p95, n_samples, n_trucks" in (
        capsys.readouterr().err)


@pytest.mark.sumo
def test_a_run_read_one_truck_at_a_time_maps_to_the_same_tables(tiny_run, tiny_map, tmp_path, monkeypatch):
    monkeypatch.setattr("analysis.rundir.steps.MAX_ROWS_PER_GROUP", 1)  # every truck a group of its own
    grouped = run_map(tiny_run, estimators=ESTIMATORS, out_dir=tmp_path)
    assert len(read_scored(tiny_run, []).steps["truck_id"].unique()) >= 3
    for name in ("edges", "route_edges", "segments"):
        pd.testing.assert_frame_equal(getattr(grouped, name), getattr(tiny_map, name), check_exact=False, rtol=1e-12)
    assert [p.name for p in grouped.files] == [p.name for p in tiny_map.files]


def _without_truck(run_dir, out_dir, truck: str):
    """A copy of a run directory whose steps and truck table lack one truck (its route then has no trucks)."""
    shutil.copytree(run_dir, out_dir, ignore=shutil.ignore_patterns("maps", CHECKPOINT_DIR))
    for path in sorted((out_dir / STEPS_DIR).glob(CHUNK_GLOB)):
        table = pq.read_table(path)
        kept = table.filter(pc.not_equal(table["truck_id"].cast("string"), truck))
        write_chunk(out_dir, chunk_index(path.name), kept)
    trucks = read_trucks(out_dir)
    write_trucks(out_dir, pa.Table.from_pandas(trucks[trucks["truck_id"] != truck], preserve_index=False))
    return out_dir


@pytest.mark.sumo
def test_a_route_without_trucks_gets_empty_profiles_and_untravelled_edges(tiny_run, tmp_path):
    trucks = read_trucks(tiny_run)
    gone = trucks.iloc[0]
    run = _without_truck(tiny_run, tmp_path / "run", gone["truck_id"])
    assert gone["route"] not in set(trucks["route"].iloc[1:])  # one truck per route: its route is empty now
    result = run_map(run, estimators=["imm_ckf"], out_dir=tmp_path / "maps")
    on_route = result.route_edges[result.route_edges["route"] == gone["route"]]
    assert len(on_route) > 0 and (on_route["n_samples"] == 0).all()
    assert gone["route"] not in set(result.segments["route"])
    assert (tmp_path / "maps" / f"elevation_{gone['route']}.png").is_file()
    assert (tmp_path / "maps" / f"along_{gone['route']}.png").is_file()


def test_a_network_of_one_straight_north_road_is_drawn(tmp_path):
    from analysis.maps.network_plot import plot_network

    shapes = NetworkShapes({"climb": np.array([[0.0, 0.0], [0.0, 3000.0]])})  # no x extent
    path = plot_network(shapes, {"est": pd.Series({"climb": 0.5})}, "error", "slope RMSE [deg]",
                        {"climb": ("climb", "climb")}, "one road", tmp_path / "north.png")
    assert matplotlib.image.imread(path).shape[0] > 100
