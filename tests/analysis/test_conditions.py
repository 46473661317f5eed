"""analysis.metrics.conditions: labels at their bin edges, closed-form accuracy per condition, a tiny real run.

Motion labels come from the path curvature κ = |r|/v: at v = 10 m/s a yaw rate
of 0.01 rad/s is κ = 1/1000 m⁻¹ (a 1000 m radius), 0.04 rad/s is 1/250 m⁻¹.
Hand-built: the slope error is 0.5° on straights and 2° in turns, the IMM's
kinematic-mode probability 0.9 and 0.2, so each motion bin's RMSE and mode
mean are those numbers.  Real: every condition family partitions the scored
samples, so its bins' counts add up to them and their pooled RMSE,
√(Σ n_b·RMSE_b² / Σ n_b), is the same overall RMSE for every family.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.metrics.conditions import DrivingConditions, condition_accuracy, format_condition_table
from analysis.rundir import read_experiment, read_steps
from analysis.metrics.samples import add_errors, read_scored
from analysis.metrics.scores import score_run
from runner.cli.main import main

DEG = 180.0 / math.pi


def _frame(**columns) -> pd.DataFrame:
    n = len(next(iter(columns.values())))
    base = {"true.yaw_rate_radps": np.zeros(n), "true.slope_rad": np.zeros(n), "true.speed_mps": np.full(n, 12.0),
            "true.shifting": np.zeros(n, bool), "true.brake": np.zeros(n, bool), "truck_class": "rigid_6t",
            "load_share": np.full(n, 0.5)}
    return pd.DataFrame({**base, **columns})


def test_motion_bins_are_curvature_bins_closed_on_the_left_at_1_over_1000_and_1_over_250_per_m():
    yaw = np.array([0.0, 0.00999, 0.01, -0.03, 0.04, -0.5, 0.02, 0.3, 0.0])
    speed = np.array([10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 40.0, 0.99, 0.0])  # 0.02 rad/s at 40 m/s: R = 2 km
    frame = _frame(**{"true.yaw_rate_radps": yaw, "true.speed_mps": speed})
    labels = DrivingConditions().labels(frame)["motion"]
    assert [label.split()[0] for label in labels] == [
        "straight", "straight", "curve", "curve", "turning", "turning", "straight", "slow", "slow"]
    assert list(labels.cat.categories) == [
        "straight R > 1000 m", "curve R 250–1000 m", "turning R ≤ 250 m", "slow v < 1 m/s"]
    custom = DrivingConditions(curvature_per_m=(1 / 500, 1 / 100), min_speed_mps=0.5).labels(frame)["motion"]
    assert custom.iloc[3] == "curve R 100–500 m" and custom.iloc[7] == "turning R ≤ 100 m"


def test_grade_bins_split_up_and_down_at_2_and_5_percent():
    grade_pct = np.array([-9.0, -5.0, -2.0, 0.0, 1.99, 2.0, 4.9, 5.0, 8.0])
    labels = DrivingConditions().labels(_frame(**{"true.slope_rad": np.arctan(grade_pct / 100)}))["grade"]
    expected = ["steep down", "moderate down", "flat |g|", "flat |g|", "flat |g|", "moderate up", "moderate up",
                "steep up", "steep up"]
    assert [" ".join(label.split()[:2]) for label in labels] == expected
    assert labels.iloc[0] == "steep down < −5 %" and labels.iloc[5] == "moderate up 2–5 %"


def test_speed_load_flag_and_fault_labels():
    frame = _frame(**{
        "true.speed_mps": [0.0, 5.0, 19.9, 25.0],
        "load_share": [0.0, 0.34, 2 / 3, 1.0],
        "true.shifting": [False, True, False, False],
        "true.brake": [True, False, False, False],
        "truck_class": ["tractor_40t", "rigid_6t", "rigid_6t", "tractor_40t"],
        "fault.a": [False, True, False, False],
        "fault.b": [False, False, False, True],
    })
    labels = DrivingConditions(speed_mps=(5.0, 20.0)).labels(frame)
    assert labels["speed"].tolist() == ["< 5 m/s", "5–20 m/s", "5–20 m/s", "≥ 20 m/s"]
    assert labels["load"].tolist() == ["load < 33%", "load 33%–67%", "load ≥ 67%", "load ≥ 67%"]
    assert labels["shifting"].tolist() == ["in gear", "shifting", "in gear", "in gear"]
    assert labels["braking"].tolist() == ["braking", "not braking", "not braking", "not braking"]
    assert labels["faults"].tolist() == ["clean", "fault active", "clean", "fault active"]
    assert labels["truck_class"].tolist() == ["tractor_40t", "rigid_6t", "rigid_6t", "tractor_40t"]
    no_faults = DrivingConditions().labels(frame.drop(columns=["fault.a", "fault.b"]))
    assert (no_faults["faults"] == "clean").all()


@pytest.mark.parametrize("kwargs, field", [
    ({"curvature_per_m": (0.004, 0.001)}, "curvature_per_m"),
    ({"min_speed_mps": 0.0}, "min_speed_mps"),
    ({"grade_pct": (0.0, 5.0)}, "grade_pct"),
    ({"grade_pct": (2.0, 5.0, 8.0)}, "grade_pct"),
    ({"speed_mps": ()}, "speed_mps"),
    ({"load_share": (0.5, 0.5)}, "load_share"),
])
def test_bad_bin_edges_are_named(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DrivingConditions(**kwargs)


def test_constant_error_per_motion_bin_gives_that_rmse_and_the_mode_mean():
    # truck u: 30 straight samples (error +0.5°), truck w: 10 straight (−0.5°) and 20 turning (+2°)
    turning = np.r_[np.zeros(40, bool), np.ones(20, bool)]
    error_deg = np.r_[np.full(30, 0.5), np.full(10, -0.5), np.full(20, 2.0)]
    slope = np.linspace(-0.03, 0.03, 60)
    frame = _frame(**{
        "truck_id": ["u"] * 30 + ["w"] * 30,
        "true.yaw_rate_radps": np.where(turning, 0.1, 0.0),  # R = 120 m at 12 m/s
        "true.slope_rad": slope,
        "true.mass_kg": 20_000.0,
        "imm.slope_rad": slope + error_deg / DEG,
        "imm.p_kinematic": np.where(turning, 0.2, 0.9),
        "rls.mass_kg": 20_000.0 * np.where(turning, 1.04, 0.97),
    })
    variants = {"imm": ["slope"], "rls": ["mass"]}
    table = condition_accuracy(add_errors(frame, variants), variants)
    motion = table[table["condition"] == "motion"].set_index("bin")
    straight, turn = motion.loc["straight R > 1000 m"], motion.loc["turning R ≤ 250 m"]
    assert "curve R 250–1000 m" not in motion.index  # bins without samples are left out
    assert (straight["n_samples"], straight["n_trucks"], turn["n_samples"], turn["n_trucks"]) == (40, 2, 20, 1)
    assert straight["imm.slope_rmse_deg"] == pytest.approx(0.5, rel=1e-9)
    assert straight["imm.slope_bias_deg"] == pytest.approx(0.25, rel=1e-9)  # (30·0.5 − 10·0.5) / 40
    assert turn["imm.slope_rmse_deg"] == pytest.approx(2.0, rel=1e-9)
    assert straight["rls.mass_rmse_pct"] == pytest.approx(3.0, rel=1e-9)
    assert turn["rls.mass_bias_pct"] == pytest.approx(4.0, rel=1e-9)
    assert (straight["imm.p_kinematic_mean"], turn["imm.p_kinematic_mean"]) == pytest.approx((0.9, 0.2))
    assert "rls.p_kinematic_mean" not in table.columns
    assert list(dict.fromkeys(table["condition"])) == list(DrivingConditions.families)


# --------------------------------------------------------------------------- a tiny real run


@pytest.fixture(scope="session")
def tiny_table(tiny_run) -> pd.DataFrame:
    return score_run(tiny_run).conditions


@pytest.mark.sumo
def test_each_family_partitions_the_scored_samples_and_pools_to_one_rmse(tiny_run, tiny_table):
    n_scored = len(read_scored(tiny_run, [], ["imm_ckf"]).steps)
    pooled = {}
    for family, group in tiny_table.groupby("condition", sort=False):
        n = group["n_samples"].to_numpy()
        assert n.sum() == n_scored, family
        for column in ("imm_ckf.slope_rmse_deg", "mffrls.mass_rmse_pct"):
            pooled.setdefault(column, []).append(math.sqrt(np.sum(n * group[column].to_numpy() ** 2) / n.sum()))
    for column, values in pooled.items():
        assert np.ptp(values) < 1e-9 * max(values), column
    assert len(pooled["imm_ckf.slope_rmse_deg"]) == len(DrivingConditions.families)


@pytest.mark.sumo
def test_fault_bin_rmse_equals_a_recomputation_from_the_raw_steps(tiny_run, tiny_table):
    warmup = read_experiment(tiny_run)["scoring"]["warmup_s"]
    raw = read_steps(tiny_run)
    raw = raw[raw["t_s"] - raw.groupby("truck_id", observed=True)["t_s"].transform("min") >= warmup]
    active = raw.filter(like="fault.").to_numpy().any(axis=1)
    assert 0 < active.sum() < len(raw)  # the paper's fault windows fall inside the scored minute
    e = np.degrees(raw["ckf_kinematic.slope_rad"].to_numpy() - raw["true.slope_rad"].to_numpy())
    faults = tiny_table[tiny_table["condition"] == "faults"].set_index("bin")
    for label, rows in (("fault active", active), ("clean", ~active)):
        assert faults.loc[label, "n_samples"] == rows.sum()
        assert faults.loc[label, "ckf_kinematic.slope_rmse_deg"] == pytest.approx(math.sqrt(np.mean(e[rows] ** 2)))
    p = raw["imm_ckf.p_kinematic"].to_numpy()
    assert faults.loc["clean", "imm_ckf.p_kinematic_mean"] == pytest.approx(p[~active].mean())


@pytest.mark.sumo
def test_the_pooled_table_carries_fleet_intervals_of_the_per_truck_rmse(tiny_run, tiny_table):
    scores = score_run(tiny_run, ["imm_ckf", "mffrls"])
    per_truck = scores.truck_conditions
    table = scores.conditions.set_index(["condition", "bin"])
    assert [c for c in scores.conditions.columns if "." in c] == [
        "imm_ckf.slope_rmse_deg", "imm_ckf.slope_bias_deg", "mffrls.mass_rmse_pct", "mffrls.mass_bias_pct",
        "imm_ckf.p_kinematic_mean", "imm_ckf.slope_truck_rmse_deg", "imm_ckf.slope_truck_rmse_deg_ci_low",
        "imm_ckf.slope_truck_rmse_deg_ci_high", "mffrls.mass_truck_rmse_pct", "mffrls.mass_truck_rmse_pct_ci_low",
        "mffrls.mass_truck_rmse_pct_ci_high"]
    for (family, label), row in table.iterrows():
        trucks = per_truck[(per_truck["condition"] == family) & (per_truck["label"] == label)
                           & (per_truck["n_samples"] >= 10)]
        slope, mass = trucks[trucks["estimator"] == "imm_ckf"], trucks[trucks["estimator"] == "mffrls"]
        assert row["imm_ckf.slope_truck_rmse_deg"] == pytest.approx(slope["rmse"].mean(), nan_ok=True)
        assert row["mffrls.mass_truck_rmse_pct"] == pytest.approx(mass["rmse_pct"].mean(), nan_ok=True)
        if len(slope):
            assert row["imm_ckf.slope_truck_rmse_deg_ci_low"] <= row["imm_ckf.slope_truck_rmse_deg"] \
                <= row["imm_ckf.slope_truck_rmse_deg_ci_high"]
    pd.testing.assert_frame_equal(tiny_table[scores.conditions.columns[:4]], scores.conditions.iloc[:, :4])
    text = format_condition_table(scores.conditions)
    assert "turning" in text and "imm_ckf.p_kinematic_mean" in text and "slope_bias" not in text
    assert "imm_ckf.slope_deg" in text and "CI" in text.splitlines()[0]


@pytest.mark.sumo
def test_cli_conditions_writes_the_score_files_and_names_an_unknown_estimator(tiny_run, tmp_path, capsys):
    out = tmp_path / "scores"
    assert main(["conditions", str(tiny_run), "--estimators", "mffrls", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "mffrls.mass_pct" in printed and "wrote" in printed
    written = pd.read_csv(out / "conditions.csv")
    assert list(written.columns[:6]) == ["condition", "bin", "n_samples", "n_trucks", "mffrls.mass_rmse_pct",
                                         "mffrls.mass_bias_pct"]
    assert (out / "fleet_scores.csv").is_file() and (out / "condition_scores.parquet").is_file()
    assert main(["conditions", str(tiny_run), "--estimators", "imm"]) == 2
    assert "unknown estimator(s) 'imm'; the run has: ffrls" in capsys.readouterr().err
