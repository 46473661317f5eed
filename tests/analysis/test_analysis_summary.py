"""analysis.metrics.summary against closed forms on a hand-made run (see conftest.py for the errors put in).

m1 on truck_a: after the 10 s warm-up, e_k = 10·k kg for k = 0..89, so
rmse = 10·√((n−1)(2n−1)/6), bias = 10·(n−1)/2, p95 = 10·0.95·(n−1) (linear
interpolation), n = 90.  m1 on truck_b: e = +200 kg.  s1: e = +0.01 rad on
both; ms: −50 kg and −0.02 rad.  The warm-up samples are 10⁶ off.

Settling times against closed forms: an error e(t) = e₀·exp(−t/τ) enters
±tol at t_c = τ·ln(e₀/tol), so on a grid of step Δt it is inside from the
first sample at or after t_c.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.rundir import (
    chunk_index, chunk_paths, estimate_column, read_experiment, read_steps, truck_groups, write_chunk, write_experiment,
)
from analysis.metrics.errors import settling_times
from analysis.metrics.registry import metrics_of
from analysis.metrics.summary import estimate_columns, fleet_means, fleet_table, format_fleet_table, summarize_run

N = 90
#: The settling-time columns of the mass rows and their tolerance (the registry's t_conv_5pct_s, t_conv_2pct_s).
SETTLING_BANDS = {"t_conv_5pct_s": 0.05, "t_conv_2pct_s": 0.02}
RAMP_RMSE = 10.0 * math.sqrt((N - 1) * (2 * N - 1) / 6)
DEG = 180.0 / math.pi


@pytest.fixture
def summary(hand_made_run) -> pd.DataFrame:
    return summarize_run(hand_made_run)


def _row(summary: pd.DataFrame, truck: str, estimator: str, quantity: str) -> pd.Series:
    rows = summary[(summary["truck_id"] == truck) & (summary["estimator"] == estimator)
                   & (summary["quantity"] == quantity)]
    assert len(rows) == 1
    return rows.iloc[0]


def test_estimate_columns_finds_mass_and_slope_outputs_of_each_variant():
    columns = ["t_s", "true.mass_kg", "true.slope_rad", "sensor.accel_long_mps2", "fault.burst:accel_long_mps2",
               "m1.mass_kg", "m1.updated", "s1.slope_rad", "s1.p_dynamic", "ms.mass_kg", "ms.slope_rad"]
    assert estimate_columns(columns) == {"m1": ["mass"], "s1": ["slope"], "ms": ["mass", "slope"]}


def test_one_row_per_truck_estimator_quantity_with_units(summary):
    keys = set(zip(summary["truck_id"], summary["estimator"], summary["quantity"]))
    assert keys == {(t, e, q) for t in ("truck_a", "truck_b")
                    for e, q in (("m1", "mass"), ("s1", "slope"), ("ms", "mass"), ("ms", "slope"))}
    assert len(summary) == len(keys)
    assert (summary["unit"] == summary["quantity"].map({"mass": "kg", "slope": "deg"})).all()
    assert (summary["run_id"] == "hand-0123456789").all()
    assert dict(zip(summary["estimator"], summary["kind"])) == {"m1": "mffrls", "s1": "imm_ckf", "ms": "rls_mf"}


def test_ramp_error_metrics_match_their_closed_forms(summary):
    row = _row(summary, "truck_a", "m1", "mass")
    assert row["n_samples"] == N
    assert row["rmse"] == pytest.approx(RAMP_RMSE, rel=1e-12)
    assert row["bias"] == pytest.approx(10.0 * (N - 1) / 2, rel=1e-12)
    assert row["p95_abs_error"] == pytest.approx(10.0 * 0.95 * (N - 1), rel=1e-12)
    assert row["max_abs_error"] == pytest.approx(10.0 * (N - 1)) and row["final_error"] == pytest.approx(10.0 * (N - 1))
    assert row["rmse_pct"] == pytest.approx(100.0 * RAMP_RMSE / 10_000.0)
    assert not row["converged"]  # 890 kg = 8.9 % over its last 20 s


def test_constant_errors_give_rmse_equal_to_abs_bias_and_slope_in_degrees(summary):
    b = _row(summary, "truck_b", "m1", "mass")
    assert (b["rmse"], b["bias"], b["p95_abs_error"]) == pytest.approx((200.0, 200.0, 200.0))
    assert bool(b["converged"])  # 1 %
    for truck in ("truck_a", "truck_b"):
        s = _row(summary, truck, "s1", "slope")
        assert (s["rmse"], s["bias"]) == pytest.approx((0.01 * DEG, 0.01 * DEG), rel=1e-9)
        assert np.isnan(s["rmse_pct"]) and pd.isna(s["converged"])
        ms = _row(summary, truck, "ms", "slope")
        assert (ms["rmse"], ms["bias"]) == pytest.approx((0.02 * DEG, -0.02 * DEG), rel=1e-9)
        mm = _row(summary, truck, "ms", "mass")
        assert (mm["rmse"], mm["bias"]) == pytest.approx((50.0, -50.0), rel=1e-12)


def test_truck_columns_and_sumo_trouble_come_from_the_run_files(summary):
    a = _row(summary, "truck_a", "m1", "mass")
    b = _row(summary, "truck_b", "m1", "mass")
    assert (a["truck_class"], a["route"], a["load_kg"], a["mass_true_kg"]) == ("rigid_6t", "highway", 4000.0, 10_000.0)
    assert (b["truck_class"], b["route"], b["mass_true_kg"]) == ("tractor_40t", "coupled", 20_000.0)
    assert (a["sumo_teleports"], a["sumo_emergency_stops"], a["removed_early"]) == (0, 1, False)
    assert (b["sumo_teleports"], b["sumo_emergency_stops"], b["removed_early"]) == (2, 0, True)


def test_fleet_table_pools_rmse_over_samples_and_counts_converged_trucks(summary):
    table = fleet_table(summary)
    assert set(table.index) == {"m1", "s1", "ms"}
    m1 = table.loc["m1"]
    assert m1["mass_rmse_kg"] == pytest.approx(math.sqrt((RAMP_RMSE**2 + 200.0**2) / 2))
    assert m1["mass_rmse_pct"] == pytest.approx((100 * RAMP_RMSE / 10_000.0 + 1.0) / 2)
    assert m1["converged_5pct"] == pytest.approx(0.5) and np.isnan(m1["slope_rmse_deg"])
    assert table.loc["s1", "slope_rmse_deg"] == pytest.approx(0.01 * DEG) and np.isnan(table.loc["s1", "mass_rmse_kg"])
    assert table.loc["ms", "mass_rmse_kg"] == pytest.approx(50.0) and table.loc["ms", "trucks"] == 2


def test_format_fleet_table_shows_each_mean_with_its_interval_and_names_the_tolerance():
    row = {"kind": "mffrls", "trucks": 2, "mass_rmse_kg": 123.456, "mass_rmse_pct": 1.5, "mass_rmse_pct_ci_low": 1.25,
           "mass_rmse_pct_ci_high": 1.75, "t_conv_5pct_s": 42.0, "t_conv_5pct_s_ci_low": 30.0,
           "t_conv_5pct_s_ci_high": 55.5, "converged_5pct": 0.5, "slope_rmse_deg": np.nan,
           "slope_rmse_deg_ci_low": np.nan, "slope_rmse_deg_ci_high": np.nan, "gated_share": 0.25}
    table = pd.DataFrame([row], index=pd.Index(["m1"], name="estimator"))
    text = format_fleet_table(table, tolerance=0.1)
    assert "converged_10%" in text and "123.5" in text and "1.5 [1.25, 1.75]" in text
    assert "42 [30, 55.5]" in text and "0.25" in text
    m1_line = text.splitlines()[-1]
    assert m1_line.split()[0] == "m1" and "—" in m1_line  # no slope estimate
    assert "CI" in text.splitlines()[0]


def test_a_run_shorter_than_the_warm_up_has_an_empty_summary_with_the_columns(hand_made_run):
    meta = read_experiment(hand_made_run)
    meta["scoring"]["warmup_s"] = 1000.0
    write_experiment(hand_made_run, meta)
    summary = summarize_run(hand_made_run)
    assert summary.empty
    assert ({"run_id", "truck_id", "estimator", "quantity", "rmse", "bias", "p95_abs_error", "unit"}
            <= set(summary.columns))


# --------------------------------------------------------------------------- settling times, step shares


def test_settling_time_of_an_exponential_decay_is_the_first_grid_time_after_its_closed_form():
    dt, tau, e0, depart = 0.1, 7.3, 0.4, 12.0
    t = depart + dt * np.arange(600)
    rel = e0 * np.exp(-(t - depart) / tau)
    ids = np.array(["decay"] * t.size)
    order = np.random.default_rng(1).permutation(t.size)  # any row order
    for tol in (0.05, 0.02):
        t_c = tau * math.log(e0 / tol)
        expected = dt * math.ceil(t_c / dt - 1e-9)
        got = settling_times(t[order], ids[order], rel[order], tol)
        assert got["decay"] == pytest.approx(expected, abs=1e-9)
        assert expected - dt < t_c <= expected + 1e-9


def test_settling_time_is_zero_inside_throughout_nan_when_it_leaves_and_a_nan_estimate_counts_outside():
    t = np.arange(10.0)
    ids = np.repeat(["inside", "leaves", "late"], 10)
    rel = np.r_[np.full(10, 0.01), np.full(9, 0.01), 0.2, np.nan, np.nan, np.full(8, 0.0)]
    got = settling_times(np.tile(t, 3), ids, rel, 0.05)
    assert got["inside"] == 0.0 and np.isnan(got["leaves"]) and got["late"] == 2.0
    # exactly on the band's edge counts as inside
    assert settling_times(t, np.array(["edge"] * 10), np.full(10, -0.05), 0.05)["edge"] == 0.0


def test_settling_times_of_the_hand_made_run_count_the_warm_up(summary):
    a, b = _row(summary, "truck_a", "m1", "mass"), _row(summary, "truck_b", "m1", "mass")
    assert np.isnan(a["t_conv_5pct_s"]) and np.isnan(a["t_conv_2pct_s"])  # the ramp leaves the band for good
    assert (b["t_conv_5pct_s"], b["t_conv_2pct_s"]) == (10.0, 10.0)  # 10⁶ kg off until the warm-up ends, then 1 %
    for truck in ("truck_a", "truck_b"):
        assert _row(summary, truck, "ms", "mass")[["t_conv_5pct_s", "t_conv_2pct_s"]].tolist() == [0.0, 0.0]
        assert np.isnan(_row(summary, truck, "s1", "slope")["t_conv_5pct_s"])


def test_gated_and_updated_shares_count_every_recorded_step(hand_made_run):
    for path in chunk_paths(hand_made_run):  # m1 gates every fourth second (t = 0, 4, 8, ...)
        steps = pq.read_table(path).to_pandas()
        steps[estimate_column("m1", "gated")] = steps["t_s"].to_numpy() % 4 == 0
        write_chunk(hand_made_run, chunk_index(path.name), pa.Table.from_pandas(steps, preserve_index=False))
    summary = summarize_run(hand_made_run)
    for truck in ("truck_a", "truck_b"):
        row = _row(summary, truck, "m1", "mass")
        assert (row["gated_share"], row["updated_share"]) == (0.25, 1.0)  # 25 of 100 steps, warm-up included
        assert np.isnan(_row(summary, truck, "s1", "slope")["gated_share"])  # s1 recorded no flags


@pytest.mark.sumo
def test_tiny_run_settling_and_shares_agree_with_a_per_truck_recomputation(tiny_run):
    summary = summarize_run(tiny_run)
    mass = summary[summary["quantity"] == "mass"]
    both = mass.dropna(subset=list(SETTLING_BANDS))
    assert (both["t_conv_2pct_s"] >= both["t_conv_5pct_s"]).all()
    assert mass.loc[mass["converged"].fillna(False).astype(bool), "t_conv_5pct_s"].notna().all()
    # One gate over the whole measurement: a step is updated or gated, not both.  The joint EKFs gate their wheel
    # speed and their accelerometer apart, so one of their steps can be both.
    one_gate = ~summary["kind"].isin(["joint_ekf", "joint_ekf_calibrated"])
    assert one_gate.any() and (~one_gate).any()
    assert (summary.loc[one_gate, "gated_share"] + summary.loc[one_gate, "updated_share"] <= 1.0).all()
    assert (summary[["gated_share", "updated_share"]] <= 1.0).all().all()
    assert ((summary["gated_share"] > 0) & (summary["updated_share"] > 0)).any()
    checked = mass[mass["estimator"].isin(["mffrls", "mffrls_offset"])]
    assert checked["t_conv_5pct_s"].notna().any() and checked["t_conv_5pct_s"].isna().any()
    raw = read_steps(tiny_run)
    for row in checked.itertuples():
        truck = raw[raw["truck_id"] == row.truck_id].sort_values("t_s")
        t = truck["t_s"].to_numpy()
        rel = np.abs(truck[f"{row.estimator}.mass_kg"].to_numpy() / truck["true.mass_kg"].to_numpy() - 1)
        for column, tol in SETTLING_BANDS.items():
            outside = np.flatnonzero(~(rel <= tol))
            expected = 0.0 if outside.size == 0 else (np.nan if outside[-1] == t.size - 1
                                                      else t[outside[-1] + 1] - t[0])
            assert getattr(row, column) == pytest.approx(expected, nan_ok=True)
        assert row.gated_share == pytest.approx(truck[f"{row.estimator}.gated"].mean())


# --------------------------------------------------------------------------- fleet means


def test_fleet_means_interval_matches_normal_theory_on_many_iid_trucks():
    rng = np.random.default_rng(3)
    n = 400
    table = pd.DataFrame({"estimator": "x", "rmse": rng.normal(10.0, 2.0, n)})
    row = fleet_means(table, ["estimator"], ["rmse"], n_resamples=20_000, seed=4).iloc[0]
    x = table["rmse"].to_numpy()
    half = 1.959964 * x.std(ddof=1) / math.sqrt(n)
    assert row["rmse"] == pytest.approx(x.mean()) and row["n_trucks"] == n and row["rmse_n"] == n
    assert row["rmse_ci_low"] == pytest.approx(x.mean() - half, abs=0.05 * half)
    assert row["rmse_ci_high"] == pytest.approx(x.mean() + half, abs=0.05 * half)


def test_fleet_means_leave_nan_out_count_booleans_and_repeat_by_seed():
    table = pd.DataFrame({
        "estimator": ["a"] * 4 + ["b"] * 2, "quantity": "mass",
        "t": [1.0, np.nan, 3.0, 5.0, np.nan, np.nan],
        "ok": pd.array([True, False, True, None, True, True], dtype="boolean"),
    })
    means = fleet_means(table, ["estimator", "quantity"], ["t", "ok"], n_resamples=500, seed=9).set_index("estimator")
    assert means.loc["a", "t"] == 3.0 and means.loc["a", "t_n"] == 3 and means.loc["a", "n_trucks"] == 4
    assert means.loc["a", "t_ci_low"] <= 3.0 <= means.loc["a", "t_ci_high"]
    assert np.isnan(means.loc["b", "t"]) and np.isnan(means.loc["b", "t_ci_low"]) and means.loc["b", "t_n"] == 0
    assert means.loc["a", "ok"] == pytest.approx(2 / 3) and means.loc["b", "ok"] == 1.0
    assert (means.loc["b", "ok_ci_low"], means.loc["b", "ok_ci_high"]) == (1.0, 1.0)
    again = fleet_means(table, ["estimator", "quantity"], ["t", "ok"], n_resamples=500, seed=9).set_index("estimator")
    pd.testing.assert_frame_equal(means, again)


@pytest.mark.sumo
def test_fleet_table_means_and_intervals_come_from_the_per_truck_rows(tiny_run):
    summary = summarize_run(tiny_run)
    table = fleet_table(summary, seed=2)
    mass = summary[(summary["quantity"] == "mass") & (summary["estimator"] == "mffrls")]
    slope = summary[(summary["quantity"] == "slope") & (summary["estimator"] == "imm_ckf")]
    assert table.loc["mffrls", "mass_rmse_pct"] == pytest.approx(mass["rmse_pct"].mean())
    assert table.loc["imm_ckf", "slope_rmse_deg"] == pytest.approx(slope["rmse"].mean())
    assert table.loc["mffrls", "gated_share"] == pytest.approx(mass["gated_share"].mean())
    for column in ("mass_rmse_pct", "slope_rmse_deg"):
        finite = table[table[column].notna()]
        assert len(finite) >= 4
        assert (finite[f"{column}_ci_low"] <= finite[column]).all()
        assert (finite[column] <= finite[f"{column}_ci_high"]).all()
        assert (finite[f"{column}_ci_low"] < finite[f"{column}_ci_high"]).all()
    assert set(metrics_of("scores")) <= set(summary.columns)


@pytest.mark.sumo
def test_summary_read_in_groups_of_trucks_is_bit_identical_to_one_read(tiny_run):
    assert len(truck_groups(tiny_run, max_rows=700)) >= 3
    pd.testing.assert_frame_equal(summarize_run(tiny_run, max_rows=700), summarize_run(tiny_run), check_exact=True)
