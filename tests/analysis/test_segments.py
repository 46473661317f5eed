"""analysis.maps.segments and analysis.maps.elevation on hand-built tables, against numpy and closed forms.

Hand-built: a route r1 of two edges whose SUMO lane position runs 1 % ahead
of the horizontal station (p = 1.01·(s − s_start)), its first edge shared
with a second route r2; estimates off by a constant per (route, edge), so
each group's RMSE is |c|, its bias c and its median over trucks of the
per-truck p95 of |e| |c|.  Tables collected over several groups of trucks
equal the tables of all samples at once.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.maps.elevation import segment_altitude, segment_slope_bands
from analysis.metrics.samples import add_errors
from analysis.maps.segments import (SegmentAccuracy, grouped_accuracy, grouped_sums, quantiles_over_trucks, station_m,
                               truck_bin_means)

DEG = 180.0 / math.pi
VARIANTS = {"s1": ["slope"], "m1": ["mass"]}
#: Constant slope error (deg) and mass error (%) put on each (route, edge).
SLOPE_ERROR_DEG = {("r1", "a"): 0.5, ("r1", "b"): -1.0, ("r2", "a"): 2.0}
MASS_ERROR_PCT = {("r1", "a"): 3.0, ("r1", "b"): -4.0, ("r2", "a"): 1.0}


def _truth() -> pd.DataFrame:
    """r1: edge a (s 0–100 m) then b (s 100–300 m); r2: edge c (0–50 m) then a (50–150 m)."""
    rows = []
    layout = {"r1": (("a", 0.0, 100.0), ("b", 100.0, 300.0)), "r2": (("c", 0.0, 50.0), ("a", 50.0, 150.0))}
    for route, edges in layout.items():
        for edge, s0, s1 in edges:
            s = np.linspace(s0, s1, 11)
            rows.append(pd.DataFrame({"route": route, "s_m": s, "edge_id": edge, "edge_pos_m": 1.01 * (s - s0)}))
    return pd.concat(rows, ignore_index=True)


def _edges() -> pd.DataFrame:
    rows = [("r1", "a", 0.0, 100.0), ("r1", "b", 100.0, 300.0), ("r2", "c", 0.0, 50.0), ("r2", "a", 50.0, 150.0)]
    table = pd.DataFrame(rows, columns=["route", "edge_id", "s_start_m", "s_end_m"])
    return table.assign(road="x", length_m=100.0, mean_abs_grade_pct=2.0, max_abs_grade_pct=3.0,
                        min_radius_m=np.inf, curve_share=0.0)


def _steps() -> pd.DataFrame:
    """Three trucks: t1 and t2 on r1 (edges a and b, 20 samples each), t3 on r2 (edge a only, 10 samples)."""
    parts = []
    for truck, route, edges in (("t1", "r1", "ab"), ("t2", "r1", "ab"), ("t3", "r2", "a")):
        for edge in edges:
            slope = np.linspace(-0.05, 0.05, 20 if route == "r1" else 10)
            mass = 10_000.0
            parts.append(pd.DataFrame({
                "truck_id": truck, "route": route, "edge": edge, "lane_pos_m": np.linspace(0.0, 50.0, len(slope)),
                "true.slope_rad": slope, "true.mass_kg": mass,
                "s1.slope_rad": slope + SLOPE_ERROR_DEG[(route, edge)] / DEG,
                "m1.mass_kg": mass * (1 + MASS_ERROR_PCT[(route, edge)] / 100),
            }))
    return add_errors(pd.concat(parts, ignore_index=True), VARIANTS)


def _tables(steps: pd.DataFrame, s_m: np.ndarray | None = None, length_m: float = 50.0) -> SegmentAccuracy:
    """The three tables of ``steps`` read at once (stations: NaN unless given)."""
    s_m = np.full(len(steps), np.nan) if s_m is None else s_m
    return SegmentAccuracy(_edges(), VARIANTS, length_m).add(steps, s_m)


def _slope_bands(steps: pd.DataFrame, s_m: np.ndarray, column: str, length_m: float) -> pd.DataFrame:
    ids = steps["truck_id"].to_numpy()
    return segment_slope_bands([truck_bin_means(s_m, steps[column].to_numpy(), ids, length_m)], length_m)


def _random_samples(n: int = 3000, seed: int = 7) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame({"truck_id": rng.choice(["t1", "t2", "t3", "t4"], n),
                          "route": rng.choice(["r1", "r2"], n), "s_m": rng.uniform(0.0, 500.0, n),
                          "s1.slope_error": rng.normal(0.2, 1.0, n), "m1.mass_error": rng.standard_t(3, n)})
    frame["edge"] = np.where(frame["s_m"] < 250.0, "a", "b")
    frame.loc[::97, "s_m"] = np.nan  # off the route: no segment
    return frame


def test_station_inverts_the_lane_position_map_and_is_nan_off_the_route():
    steps = pd.DataFrame({
        "route": ["r1", "r1", "r2", "r1", "r1"],
        "edge": ["a", "b", "a", ":j_0", "c"],  # a junction-internal lane, and an edge of another route
        "lane_pos_m": [50.5, 101.0, 10.1, 1.0, 5.0],
    })
    s = station_m(steps, _truth())
    np.testing.assert_allclose(s[:3], [50.0, 200.0, 60.0], rtol=1e-12)
    assert np.isnan(s[3:]).all()


def test_constant_error_per_route_edge_gives_that_rmse_bias_and_p95():
    table = _tables(_steps()).route_edges.set_index(["route", "edge_id"])
    for key, error in SLOPE_ERROR_DEG.items():
        assert table.loc[key, "s1.slope_rmse_deg"] == pytest.approx(abs(error), rel=1e-9)
        assert table.loc[key, "s1.slope_bias_deg"] == pytest.approx(error, rel=1e-9)
        assert table.loc[key, "s1.slope_median_truck_p95_deg"] == pytest.approx(abs(error), rel=1e-9)
        assert table.loc[key, "m1.mass_rmse_pct"] == pytest.approx(abs(MASS_ERROR_PCT[key]), rel=1e-9)
        assert table.loc[key, "m1.mass_bias_pct"] == pytest.approx(MASS_ERROR_PCT[key], rel=1e-9)
    # per route the shared edge a is counted apart: two trucks of r1, one of r2
    assert table.loc[("r1", "a"), ["n_samples", "n_trucks"]].tolist() == [40, 2]
    assert table.loc[("r2", "a"), ["n_samples", "n_trucks"]].tolist() == [10, 1]


def test_untravelled_edge_keeps_its_row_with_zero_samples_and_no_metrics():
    table = _tables(_steps()).route_edges
    assert list(zip(table["route"], table["edge_id"])) == [("r1", "a"), ("r1", "b"), ("r2", "c"), ("r2", "a")]
    row = table.set_index(["route", "edge_id"]).loc[("r2", "c")]
    assert row["n_samples"] == 0 and row["n_trucks"] == 0
    assert np.isnan(row["s1.slope_rmse_deg"]) and np.isnan(row["m1.mass_bias_pct"])


def test_a_network_edge_shared_by_two_routes_is_one_row_pooling_both():
    steps = _steps()
    table = _tables(steps).network_edges.set_index("edge_id")
    assert list(table.index) == ["a", "b", "c"]
    assert table.loc["a", "routes"] == "r1;r2" and table.loc["b", "routes"] == "r1"
    assert table.loc["a", ["n_samples", "n_trucks"]].tolist() == [50, 3]
    on_a = steps[steps["edge"] == "a"]  # t1, t2: 20 samples at 0.5° each, t3: 10 at 2°
    assert table.loc["a", "s1.slope_rmse_deg"] == pytest.approx(math.sqrt((40 * 0.25 + 10 * 4.0) / 50), rel=1e-9)
    assert table.loc["a", "s1.slope_bias_deg"] == pytest.approx((40 * 0.5 + 10 * 2.0) / 50, rel=1e-9)
    per_truck = on_a.groupby("truck_id")["s1.slope_error"].apply(lambda e: np.percentile(np.abs(e), 95))
    assert table.loc["a", "s1.slope_median_truck_p95_deg"] == pytest.approx(np.median(per_truck), rel=1e-12) == 0.5
    assert table["n_samples"].sum() == len(steps)
    assert table.loc["c", "n_samples"] == 0 and np.isnan(table.loc["c", "m1.mass_median_truck_p95_pct"])


def test_samples_off_the_scenario_edges_are_left_out_of_the_network_table():
    steps = _steps()
    steps.loc[:4, "edge"] = ":junction_0_0"
    table = _tables(steps).network_edges
    assert table["n_samples"].sum() == len(steps) - 5


def test_grouped_accuracy_matches_numpy_per_group():
    frame = _random_samples()
    table = grouped_accuracy([grouped_sums(frame, ["route"], VARIANTS)], ["route"], VARIANTS).set_index("route")
    for route, group in frame.groupby("route"):
        for variant, quantity, unit in (("s1", "slope", "deg"), ("m1", "mass", "pct")):
            e = group[f"{variant}.{quantity}_error"].to_numpy()
            assert table.loc[route, f"{variant}.{quantity}_rmse_{unit}"] == pytest.approx(np.sqrt(np.mean(e**2)))
            assert table.loc[route, f"{variant}.{quantity}_bias_{unit}"] == pytest.approx(np.mean(e))
            per_truck = [np.percentile(np.abs(g), 95)
                         for _, g in group.groupby("truck_id")[f"{variant}.{quantity}_error"]]
            assert (table.loc[route, f"{variant}.{quantity}_median_truck_p95_{unit}"]
                    == pytest.approx(np.median(per_truck)))
        assert table.loc[route, "n_trucks"] == group["truck_id"].nunique()


def test_segments_match_numpy_and_their_weighted_rmse_squared_is_the_pooled_one():
    frame = _random_samples()
    s = frame["s_m"].to_numpy()
    table = SegmentAccuracy(_edges(), VARIANTS, 50.0).add(frame, s).segments
    mapped = frame[np.isfinite(s)]
    assert table["n_samples"].sum() == len(mapped)
    j = np.floor(mapped["s_m"].to_numpy() / 50.0)
    for _, row in table.sample(5, random_state=1).iterrows():
        e = mapped["s1.slope_error"].to_numpy()[(mapped["route"].to_numpy() == row["route"]) & (j == row["segment"])]
        assert row["n_samples"] == e.size
        assert row["s1.slope_rmse_deg"] == pytest.approx(np.sqrt(np.mean(e**2)))
        assert (row["s_start_m"], row["s_end_m"]) == (50.0 * row["segment"], 50.0 * (row["segment"] + 1))
    for route, group in table.groupby("route"):
        pooled = mapped.loc[mapped["route"] == route, "m1.mass_error"].to_numpy()
        weighted = np.sum(group["n_samples"] * group["m1.mass_rmse_pct"] ** 2)
        assert weighted == pytest.approx(pooled.size * np.mean(pooled**2), rel=1e-10)
    with pytest.raises(ValueError, match=r"segment length_m = 0\.0 must be > 0"):
        SegmentAccuracy(_edges(), VARIANTS, 0.0)


def test_slope_bands_are_quantiles_over_trucks_of_each_trucks_segment_mean():
    # segment 0: truck means 1, 2, 3, 10 (t1 has two samples 0 and 2); segment 1: one truck
    steps = pd.DataFrame({"truck_id": ["t1", "t1", "t2", "t3", "t4", "t1"],
                          "slope": [0.0, 2.0, 2.0, 3.0, 10.0, 5.0]})
    s = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 12.0])
    bands = _slope_bands(steps, s, "slope", length_m=10.0)
    assert bands["segment"].tolist() == [0, 1] and bands["n_trucks"].tolist() == [4, 1]
    means = np.array([1.0, 2.0, 3.0, 10.0])
    assert bands.loc[0, ["q10", "q50", "q90"]].tolist() == pytest.approx(np.quantile(means, [0.1, 0.5, 0.9]))
    assert bands.loc[1, ["q10", "q50", "q90"]].tolist() == pytest.approx([5.0, 5.0, 5.0])


def test_altitude_from_the_true_chord_slopes_is_the_closed_form_profile():
    # z(s) = 100 + a·s² + b·s: the chord slope of [s_j, s_j + L] is atan of its mean grade
    a, b, length = 2e-5, 0.01, 50.0
    s_true = np.linspace(0.0, 2000.0, 4001)
    z_true = 100.0 + a * s_true**2 + b * s_true
    segment = np.arange(4, 40)
    s0 = segment * length
    chord = np.arctan(a * (2 * s0 + length) + b)
    s_hat, z_hat = segment_altitude(segment, chord, length, s_true, z_true)
    np.testing.assert_allclose(s_hat, np.arange(4, 41) * length)
    np.testing.assert_allclose(z_hat, 100.0 + a * s_hat**2 + b * s_hat, rtol=0, atol=1e-9)


def test_altitude_from_sampled_true_slopes_stays_within_the_discretisation_error():
    a, length = 3e-5, 50.0
    s = np.arange(0.0, 3000.0, 1.0) + 0.5
    steps = pd.DataFrame({"truck_id": "t1", "slope": np.arctan(2 * a * s)})
    bands = _slope_bands(steps, s, "slope", length)
    s_true = np.linspace(0.0, 3000.0, 3001)
    s_hat, z_hat = segment_altitude(bands["segment"].to_numpy(), bands["q50"].to_numpy(), length, s_true,
                                    a * s_true**2)
    # atan is nearly linear at these grades: the segment mean of β is the chord's to within 1e-6 rad
    np.testing.assert_allclose(z_hat, a * s_hat**2, atol=0.01)


def test_a_segment_without_data_breaks_the_profile_and_restarts_at_the_truth():
    s_true = np.array([0.0, 1000.0])
    z_true = np.array([0.0, 100.0])  # grade 0.1
    s_hat, z_hat = segment_altitude(np.array([0, 1, 5]), np.zeros(3), 100.0, s_true, z_true)
    np.testing.assert_array_equal(s_hat[:3], [0.0, 100.0, 200.0])
    assert np.isnan(s_hat[3]) and np.isnan(z_hat[3])
    np.testing.assert_allclose(z_hat[[0, 1, 2, 4, 5]], [0.0, 0.0, 0.0, 50.0, 50.0])


def test_tables_collected_over_groups_of_trucks_equal_the_tables_of_all_samples():
    frame = _random_samples(n=6000, seed=3)
    s = frame["s_m"].to_numpy()
    whole = _tables(frame, s)
    split = SegmentAccuracy(_edges(), VARIANTS, 50.0)
    for trucks in (["t1"], ["t2", "t3"], ["t4"]):
        rows = frame["truck_id"].isin(trucks).to_numpy()
        split.add(frame[rows], s[rows])
    for name in ("route_edges", "network_edges", "segments"):
        pd.testing.assert_frame_equal(getattr(split, name), getattr(whole, name), check_exact=False, rtol=1e-12)
    assert (whole.segments["n_trucks"] > 1).any()  # the groups' trucks meet in segments: n_trucks adds up there


def test_quantiles_over_trucks_of_each_trucks_bin_mean_against_numpy():
    rng = np.random.default_rng(11)
    s = rng.uniform(0.0, 300.0, 2000)
    value = rng.normal(0.0, 1.0, 2000)
    ids = rng.choice([f"t{k}" for k in range(7)], 2000)
    bands = quantiles_over_trucks([truck_bin_means(s, value, ids, 100.0)], (0.1, 0.5, 0.9))
    assert bands["bin"].tolist() == [0, 1, 2]
    for _, row in bands.iterrows():
        rows = np.floor(s / 100.0) == row["bin"]
        means = pd.Series(value[rows]).groupby(ids[rows]).mean().to_numpy()
        assert (row["n_samples"], row["n_trucks"]) == (rows.sum(), means.size)
        assert row[["q10", "q50", "q90"]].tolist() == pytest.approx(np.quantile(means, [0.1, 0.5, 0.9]), rel=1e-12)
    empty = quantiles_over_trucks([truck_bin_means(s[:0], value[:0], ids[:0], 100.0)], (0.1, 0.5, 0.9))
    assert empty.empty and list(empty.columns) == ["bin", "n_samples", "n_trucks", "q10", "q50", "q90"]
    with pytest.raises(ValueError, match=r"segment length_m = -1\.0 must be > 0"):
        truck_bin_means(s, value, ids, -1.0)
