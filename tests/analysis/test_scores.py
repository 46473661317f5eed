"""analysis.metrics.scores and the per-truck condition scores: closed forms on hand-built samples, a tiny real run, the CLI.

Hand-built: truck u drives 20 straight samples with slope error +0.5° and
20 turning samples with a ramp error 0.1°·k (k = 0…19), so in turns
rmse = 0.1·√(Σk²/20), bias = 0.95°, p95 = 0.1·0.95·19 (linear
interpolation); truck w drives 30 straight samples at −0.5°.  The mass error is
a constant +2 % on u (m = 10 t) and −1 % on w (m = 40 t): 200 kg and −400 kg.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.metrics.conditions import DrivingConditions, condition_truck_scores
from analysis.rundir import (
    EXPERIMENT_FILE, MANIFEST_FILE, RUN_FILE, SCENARIO_DIR, STEPS_DIR, TRUCKS_FILE, read_experiment, read_steps,
    truck_groups, write_experiment, write_manifest,
)
from analysis.metrics.samples import read_scored
from analysis.metrics.scores import ALL, FILES, SCORE_METRICS, fleet_scores, metric_table, score_run, write_scores
from analysis.metrics.summary import fleet_means
from runner.cli.main import main

DEG = 180.0 / math.pi


def _hand_built() -> pd.DataFrame:
    k = np.arange(20.0)
    n_u, n_w = 40, 30
    turning = np.r_[np.zeros(20, bool), np.ones(20, bool), np.zeros(n_w, bool)]
    slope_error = np.r_[np.full(20, 0.5), 0.1 * k, np.full(n_w, -0.5)]
    mass = np.r_[np.full(n_u, 10_000.0), np.full(n_w, 40_000.0)]
    slope = np.linspace(-0.04, 0.04, n_u + n_w)
    return pd.DataFrame({
        "truck_id": ["u"] * n_u + ["w"] * n_w,
        "true.yaw_rate_radps": np.where(turning, 0.1, 0.0),
        "true.speed_mps": 10.0,  # turning: R = 100 m
        "true.slope_rad": slope,
        "true.mass_kg": mass,
        "mass_true_kg": mass,
        "true.shifting": False,
        "true.brake": False,
        "truck_class": np.r_[["rigid_6t"] * n_u, ["tractor_40t"] * n_w],
        "load_share": 0.5,
        "imm.slope_rad": slope + slope_error / DEG,
        "rls.mass_kg": mass * np.r_[np.full(n_u, 1.02), np.full(n_w, 0.99)],
    })


@pytest.fixture(scope="module")
def hand_scores() -> pd.DataFrame:
    return condition_truck_scores(_hand_built(), {"imm": ["slope"], "rls": ["mass"]})


def _one(table: pd.DataFrame, **keys) -> pd.Series:
    rows = table
    for name, value in keys.items():
        rows = rows[rows[name] == value]
    assert len(rows) == 1, keys
    return rows.iloc[0]


def test_per_truck_condition_metrics_match_their_closed_forms(hand_scores):
    turn = _one(hand_scores, truck_id="u", estimator="imm", condition="motion", label="turning R ≤ 250 m")
    k = np.arange(20.0)
    assert turn["n_samples"] == 20 and turn["unit"] == "deg" and turn["quantity"] == "slope"
    assert turn["rmse"] == pytest.approx(0.1 * math.sqrt(np.sum(k**2) / 20), rel=1e-9)
    assert turn["bias"] == pytest.approx(0.95, rel=1e-9)
    assert turn["p95_abs_error"] == pytest.approx(0.1 * 0.95 * 19, rel=1e-9)
    assert np.isnan(turn["rmse_pct"])
    straight_w = _one(hand_scores, truck_id="w", estimator="imm", condition="motion", label="straight R > 1000 m")
    assert (straight_w["n_samples"], straight_w["rmse"], straight_w["bias"]) == pytest.approx((30, 0.5, -0.5))
    mass_w = _one(hand_scores, truck_id="w", estimator="rls", condition="truck_class", label="tractor_40t")
    assert (mass_w["unit"], mass_w["rmse"], mass_w["bias"], mass_w["rmse_pct"]) == pytest.approx(
        ("kg", 400.0, -400.0, 1.0))
    assert _one(hand_scores, truck_id="u", estimator="rls", condition="faults", label="clean")["rmse_pct"] == \
        pytest.approx(2.0)
    # w never turns: no row; labels come in family order and then in their own order
    assert hand_scores.query("truck_id == 'w' and label == 'turning R ≤ 250 m'").empty
    assert list(dict.fromkeys(hand_scores["condition"])) == list(DrivingConditions.families)
    motion = hand_scores.query("estimator == 'imm' and condition == 'motion'")["label"].tolist()
    assert motion == ["straight R > 1000 m", "straight R > 1000 m", "turning R ≤ 250 m"]


def test_fleet_scores_average_trucks_with_enough_samples_per_label(hand_scores):
    summary = pd.DataFrame({
        "estimator": ["imm", "imm", "rls", "rls"], "kind": ["imm_ckf", "imm_ckf", "ffrls", "ffrls"],
        "quantity": ["slope", "slope", "mass", "mass"], "unit": ["deg", "deg", "kg", "kg"],
        **{m: [1.0, 3.0, 5.0, 7.0] for m in ("rmse", "rmse_pct", "bias", "p95_abs_error", "max_abs_error",
                                               "t_conv_5pct_s", "t_conv_2pct_s", "gated_share", "updated_share")},
        "converged": pd.array([pd.NA, pd.NA, True, False], dtype="boolean"),
    })
    fleet = fleet_scores(summary, hand_scores, n_resamples=500, seed=1, min_samples=25)
    overall = fleet[fleet["condition"] == ALL].set_index("estimator")
    assert overall.loc["imm", "rmse"] == 2.0 and overall.loc["rls", "converged"] == 0.5
    assert overall.loc["imm", "kind"] == "imm_ckf" and overall.loc["imm", "n_trucks"] == 2
    straight = _one(fleet, estimator="imm", condition="motion", label="straight R > 1000 m")
    assert straight["n_trucks"] == 1 and straight["rmse"] == pytest.approx(0.5)  # u has 20 < 25 samples there
    assert fleet.query("condition == 'motion' and label == 'turning R ≤ 250 m'").empty
    u_and_w = _one(fleet, estimator="rls", condition="faults", label="clean")
    assert u_and_w["n_trucks"] == 2 and u_and_w["rmse_pct"] == pytest.approx(1.5)
    assert u_and_w["rmse_ci_low"] <= u_and_w["rmse"] <= u_and_w["rmse_ci_high"]
    assert np.isnan(u_and_w["t_conv_5pct_s"])  # a whole-record metric: only on the "all" rows
    assert list(fleet.columns[:7]) == ["estimator", "kind", "quantity", "unit", "condition", "label", "n_trucks"]
    assert {f"{m}{t}" for m in SCORE_METRICS for t in ("", "_ci_low", "_ci_high", "_n")} <= set(fleet.columns)


# --------------------------------------------------------------------------- a tiny real run


@pytest.fixture(scope="module")
def tiny_scores(tiny_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("scores")
    return write_scores(tiny_run, out, seed=3) + (out,)


@pytest.mark.sumo
def test_write_scores_writes_every_file_atomically_and_they_hold_the_tables(tiny_scores):
    scores, paths, out = tiny_scores
    assert [p.name for p in paths] == list(FILES) and all(p.parent == out for p in paths)
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)  # no temporary file left
    pd.testing.assert_frame_equal(pd.read_parquet(out / "condition_scores.parquet"), scores.truck_conditions)
    from_csv = pd.read_csv(out / "condition_scores.csv")
    np.testing.assert_allclose(from_csv["rmse"], scores.truck_conditions["rmse"], rtol=1e-12)
    assert list(pd.read_csv(out / "fleet_scores.csv").columns) == list(scores.fleet.columns)
    assert (scores.truck_conditions["run_id"] == read_experiment(scores.run_dir)["run_id"]).all()


@pytest.mark.sumo
def test_fleet_rows_are_fleet_means_of_the_per_truck_tables(tiny_scores):
    scores, _paths, _out = tiny_scores
    overall = scores.fleet[scores.fleet["condition"] == ALL]
    direct = fleet_means(scores.summary, ["estimator", "kind", "quantity", "unit"], ["rmse", "gated_share"],
                         n_resamples=2000, seed=3)
    pd.testing.assert_frame_equal(overall[direct.columns].reset_index(drop=True), direct)
    faults = scores.truck_conditions.query("estimator == 'imm_ckf' and condition == 'faults' and n_samples >= 10")
    row = _one(scores.fleet, estimator="imm_ckf", condition="faults", label="fault active")
    active = faults[faults["label"] == "fault active"]
    assert row["n_trucks"] == len(active) >= 2 and row["rmse"] == pytest.approx(active["rmse"].mean())


@pytest.mark.sumo
def test_per_truck_fault_window_rmse_equals_a_recomputation_from_the_raw_steps(tiny_run, tiny_scores):
    scores = tiny_scores[0]
    warmup = read_experiment(tiny_run)["scoring"]["warmup_s"]
    raw = read_steps(tiny_run)
    raw = raw[raw["t_s"] - raw.groupby("truck_id", observed=True)["t_s"].transform("min") >= warmup]
    active = raw.filter(like="fault.").to_numpy().any(axis=1)
    e = np.degrees(raw["imm_ckf.slope_rad"].to_numpy() - raw["true.slope_rad"].to_numpy())
    checked = 0
    for truck in raw["truck_id"].unique():
        rows = (raw["truck_id"] == truck).to_numpy() & active
        if not rows.any():
            continue
        row = _one(scores.truck_conditions, truck_id=str(truck), estimator="imm_ckf", condition="faults",
                   label="fault active")
        assert row["n_samples"] == rows.sum()
        assert row["rmse"] == pytest.approx(math.sqrt(np.mean(e[rows] ** 2)), rel=1e-9)
        assert row["p95_abs_error"] == pytest.approx(np.quantile(np.abs(e[rows]), 0.95), rel=1e-9)
        checked += 1
    assert checked >= 2


@pytest.mark.sumo
def test_each_family_partitions_every_trucks_samples(tiny_run, tiny_scores):
    scores = tiny_scores[0]
    n_per_truck = read_scored(tiny_run, [], ["mffrls"]).steps.groupby("truck_id", observed=True).size()
    mass = scores.truck_conditions[scores.truck_conditions["estimator"] == "mffrls"]
    sums = mass.groupby(["condition", "truck_id"])["n_samples"].sum().unstack("truck_id")
    for truck, n in n_per_truck.items():
        assert (sums[str(truck)] == n).all(), truck


@pytest.mark.sumo
def test_same_seed_same_files_another_seed_other_intervals(tiny_run, tiny_scores, tmp_path):
    scores, _paths, out = tiny_scores
    again, _ = write_scores(tiny_run, tmp_path / "a", seed=3)
    assert (tmp_path / "a" / "fleet_scores.csv").read_bytes() == (out / "fleet_scores.csv").read_bytes()
    other, _ = write_scores(tiny_run, tmp_path / "b", seed=4)
    pd.testing.assert_series_equal(other.fleet["rmse"], scores.fleet["rmse"])
    assert not np.allclose(other.fleet["rmse_ci_low"], scores.fleet["rmse_ci_low"], equal_nan=True)


@pytest.mark.sumo
def test_metric_table_has_one_cell_per_variant_and_label(tiny_scores):
    scores = tiny_scores[0]
    table = metric_table(scores.fleet, "rmse")
    assert table.index[0] == (ALL, ALL) and "imm_ckf.slope [deg]" in table.columns
    assert "mffrls.mass [kg]" in table.columns
    cell = table.loc[(ALL, ALL), "imm_ckf.slope [deg]"]
    row = _one(scores.fleet, estimator="imm_ckf", condition=ALL)
    assert cell.startswith(f"{row['rmse']:.3g} [")
    shares = metric_table(scores.fleet, "gated_share")
    assert list(shares.index) == [(ALL, ALL)] and "mffrls.mass [share]" in shares.columns
    with pytest.raises(ValueError, match="unknown metric 'rmsd' for scores; available: rmse, rmse_pct"):
        metric_table(scores.fleet, "rmsd")


# --------------------------------------------------------------------------- the command line and bad input


@pytest.mark.sumo
def test_cli_scores_prints_the_metric_tables_and_writes_the_files(tiny_run, tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["scores", str(tiny_run), "--estimators", "imm_ckf", "mffrls", "--metric", "rmse", "gated_share",
                 "--out", str(out), "--resamples", "200"]) == 0
    printed = capsys.readouterr().out
    assert "rmse: per-truck value" in printed and "gated_share: per-truck value" in printed
    assert "fault active" in printed and "imm_ckf.slope [deg]" in printed and "ffrls" not in printed.replace(
        "mffrls", "")
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    assert set(pd.read_csv(out / "fleet_scores.csv")["estimator"]) == {"imm_ckf", "mffrls"}


@pytest.mark.sumo
@pytest.mark.parametrize("args, message", [
    (["--metric", "rmsd"], "unknown metric 'rmsd' for scores; available: rmse, rmse_pct, bias"),
    (["--estimators", "imm"], "unknown estimator(s) 'imm'; the run has: ffrls, mffrls"),
])
def test_cli_scores_names_an_unknown_metric_or_estimator(tiny_run, tmp_path, capsys, args, message):
    assert main(["scores", str(tiny_run), "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and str(tiny_run) in err
    assert not any(tmp_path.iterdir())  # nothing written


def test_cli_scores_names_what_a_directory_without_results_lacks(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["scores", str(empty)]) == 2
    assert f"{empty / MANIFEST_FILE}: not found" in capsys.readouterr().err
    write_manifest(empty, "running", [], 0, None, record_every=1, step_s=0.1)
    assert main(["conditions", str(empty)]) == 2
    assert f"{empty}: no recorded steps" in capsys.readouterr().err


@pytest.mark.sumo
def test_score_run_of_a_directory_without_the_experiment_names_it(tiny_run, tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in (MANIFEST_FILE, TRUCKS_FILE):
        (broken / name).write_bytes((tiny_run / name).read_bytes())
    (broken / STEPS_DIR).symlink_to(tiny_run / STEPS_DIR)
    with pytest.raises(FileNotFoundError, match=f"{broken / EXPERIMENT_FILE}: not found"):
        score_run(broken)
    assert Path(broken / STEPS_DIR).is_dir()


@pytest.mark.sumo
def test_a_run_shorter_than_the_warm_up_gets_empty_score_files_and_says_so(tiny_run, tmp_path, capsys):
    short = tmp_path / "short"
    short.mkdir()
    for name in (MANIFEST_FILE, TRUCKS_FILE, RUN_FILE):
        (short / name).write_bytes((tiny_run / name).read_bytes())
    for name in (STEPS_DIR, SCENARIO_DIR):
        (short / name).symlink_to(tiny_run / name)
    experiment = read_experiment(tiny_run)
    experiment["scoring"]["warmup_s"] = 1000.0
    write_experiment(short, experiment)
    assert main(["conditions", str(short)]) == 0
    assert "no scored samples" in capsys.readouterr().out
    scores = score_run(short)
    assert scores.summary.empty and scores.truck_conditions.empty and scores.fleet.empty
    assert pd.read_csv(short / "fleet_scores.csv").empty and "rmse_ci_low" in pd.read_csv(short / "fleet_scores.csv")


@pytest.mark.sumo
def test_scores_read_in_groups_of_trucks_equal_one_read(tiny_run, tiny_scores):
    scores, _paths, _out = tiny_scores
    grouped = score_run(tiny_run, seed=3, max_rows=700)  # at least three groups of whole trucks
    assert len(truck_groups(tiny_run, max_rows=700)) >= 3
    for name in ("summary", "truck_conditions", "fleet"):  # per truck, and fleet means of per-truck values
        pd.testing.assert_frame_equal(getattr(grouped, name), getattr(scores, name), check_exact=True)
    # pooled over samples: merged from the groups' sums, equal up to the order of summation
    pd.testing.assert_frame_equal(grouped.conditions, scores.conditions, check_exact=False, rtol=1e-12, atol=0)
    assert (grouped.conditions["n_trucks"] > 1).any()  # labels shared by trucks of different groups
