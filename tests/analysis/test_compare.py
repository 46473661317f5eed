"""analysis.compare.compare: tests by hand and closed form, pairing of summary rows, two tiny real runs pooled.

Sign test: with n' untied pairs and k = min(n₋, n₊) the two-sided p-value is
2·Σ_{j≤k} C(n', j)/2^{n'}, e.g. k = 1 of 10 → 2·(1 + 10)/1024.  Wilcoxon: the
exact null distribution of W₊ by enumerating all 2ⁿ sign patterns.  Holm: by
hand on known p-values.  Bootstrap: a constant difference has a zero-width
interval at that constant; for many trucks the percentile interval approaches
d̄ ± 1.96·s/√n.  Ranks and mean ranks on a hand-made table.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.compare.compare import (
    TABLE_COLUMNS,
    compare_runs,
    compare_variants,
    format_comparison,
    paired_rmse,
    pooled_summary,
    run_compare,
)
from analysis.compare.paired import PairedComparison, holm_adjust, sign_test_p, wilcoxon_p
from analysis.compare.ranking import paired_against, rank_variants, truck_values
from analysis.metrics.registry import metrics_of
from analysis.rundir import SUMMARY_FILE, load_summary, write_summary
from runner.cli.main import main
from runner.experiment.schema import parse_experiment
from estimators.bank import VariantSpec
from runner.execute.replay import replay_run
from runner.execute.run import run_experiment


@pytest.mark.parametrize("better, worse, p", [
    (1, 9, 2 * (1 + 10) / 1024),
    (9, 1, 2 * (1 + 10) / 1024),
    (0, 10, 2 / 1024),
    (3, 7, 2 * (1 + 10 + 45 + 120) / 1024),
    (5, 5, 1.0),  # 2·638/1024 > 1: capped
    (0, 0, 1.0),
    (0, 1, 1.0),
])
def test_sign_test_p_equals_the_binomial_tail_by_hand(better, worse, p):
    assert sign_test_p(better, worse) == pytest.approx(p, rel=1e-15)


def test_sign_test_stays_finite_for_large_counts():
    p = sign_test_p(400, 600)
    assert 0.0 < p < 1e-9


def test_sign_test_rejects_negative_counts():
    with pytest.raises(ValueError, match="n_better = -1"):
        sign_test_p(-1, 3)


def test_counts_share_mean_and_sign_test_of_known_pairs():
    # 7 trucks where A is 1 better, 3 where A is 2 worse, 2 ties
    b = np.linspace(1.0, 2.0, 12)
    a = b + np.r_[np.full(7, -1.0), np.full(3, 2.0), np.zeros(2)]
    c = PairedComparison(n_resamples=2000, seed=3).fit(a, b)
    assert (c.n_trucks_, c.n_a_better_, c.n_b_better_, c.n_ties_) == (12, 7, 3, 2)
    assert c.share_a_better_ == pytest.approx(7 / 12)
    assert c.mean_difference_ == pytest.approx((-7.0 + 6.0) / 12)
    assert (c.mean_a_, c.mean_b_) == pytest.approx((a.mean(), b.mean()))
    assert c.sign_test_p_ == pytest.approx(2 * (1 + 10 + 45 + 120) / 1024)
    assert c.ci_[0] < c.mean_difference_ < c.ci_[1]


def test_constant_difference_has_a_zero_width_interval():
    c = PairedComparison(n_resamples=500).fit(np.full(9, 2.5), np.full(9, 1.25))
    assert c.ci_ == pytest.approx((1.25, 1.25), abs=1e-12)
    assert c.sign_test_p_ == pytest.approx(2 / 512)


def test_bootstrap_interval_is_seeded_and_approaches_the_normal_interval():
    rng = np.random.default_rng(11)
    d = rng.normal(0.3, 1.0, 400)
    b = rng.uniform(1.0, 2.0, 400)
    first = PairedComparison(seed=5).fit(b + d, b)
    assert PairedComparison(seed=5).fit(b + d, b).ci_ == first.ci_
    assert PairedComparison(seed=6).fit(b + d, b).ci_ != first.ci_
    half_width = 1.959964 * d.std(ddof=1) / np.sqrt(d.size)
    assert first.ci_ == pytest.approx((d.mean() - half_width, d.mean() + half_width), abs=0.1 * half_width)
    wider = PairedComparison(confidence=0.99, seed=5).fit(b + d, b)
    assert wider.ci_[0] < first.ci_[0] and wider.ci_[1] > first.ci_[1]


@pytest.mark.parametrize("kwargs, field", [({"n_resamples": 0}, "n_resamples"), ({"confidence": 1.0}, "confidence")])
def test_bad_hyperparameters_are_named(kwargs, field):
    with pytest.raises(ValueError, match=field):
        PairedComparison(**kwargs)


def test_fit_rejects_unequal_empty_or_non_finite_inputs():
    with pytest.raises(ValueError, match=r"shapes \(3,\) and \(2,\)"):
        PairedComparison().fit(np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="non-empty"):
        PairedComparison().fit(np.ones(0), np.ones(0))
    with pytest.raises(ValueError, match="finite"):
        PairedComparison().fit(np.array([1.0, np.nan]), np.ones(2))


def _summary_rows(run_id: str, truck: str, estimator: str, quantity: str, rmse: float, mass_true_kg: float = np.nan):
    return {"run_id": run_id, "truck_id": truck, "estimator": estimator, "quantity": quantity, "rmse": rmse,
            "mass_true_kg": mass_true_kg}


def test_paired_rmse_keys_trucks_by_run_uses_percent_for_mass_and_drops_unpaired_trucks():
    summary = pd.DataFrame([
        _summary_rows("r1", "t0", "A", "slope", 1.0), _summary_rows("r1", "t0", "B", "slope", 2.0),
        _summary_rows("r2", "t0", "A", "slope", 3.0), _summary_rows("r2", "t0", "B", "slope", 1.5),
        _summary_rows("r2", "t1", "A", "slope", 4.0),  # no B on this truck
        _summary_rows("r1", "t0", "A", "mass", 500.0, 10_000.0),
        _summary_rows("r1", "t0", "B", "mass", 300.0, 10_000.0),
    ])
    slope = paired_rmse(summary, "A", "B", "slope")
    assert slope.to_dict("list") == {"run_id": ["r1", "r2"], "truck_id": ["t0", "t0"], "rmse_a": [1.0, 3.0],
                                     "rmse_b": [2.0, 1.5]}
    mass = paired_rmse(summary, "A", "B", "mass")
    assert mass[["rmse_a", "rmse_b"]].values.tolist() == [[5.0, 3.0]]
    with pytest.raises(ValueError, match="unknown estimator 'C' for slope; available: A, B"):
        paired_rmse(summary, "A", "C", "slope")
    with pytest.raises(ValueError, match="unknown quantity 'speed'; available: slope, mass"):
        paired_rmse(summary, "A", "B", "speed")


def _exact_wilcoxon_p(d: np.ndarray) -> float:
    """Two-sided p of W₊ (sum of the ranks of |d| with d > 0) from all 2ⁿ equally likely sign patterns."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1.0
    observed = ranks[d > 0].sum()
    null = np.array([ranks[list(signs)].sum() for signs in itertools.product([False, True], repeat=d.size)])
    return min(1.0, 2.0 * min(np.mean(null <= observed), np.mean(null >= observed)))


@pytest.mark.parametrize("d", [
    np.array([-0.3, -1.2, 0.4, -2.0, -0.7, 1.1, -0.05, -3.0, -0.9, 0.2]),
    np.array([0.5, 1.5, 2.5, -0.1, 3.5, 4.5, 5.5, 6.5]),
    -np.arange(1.0, 9.0),
])
def test_wilcoxon_p_equals_the_enumerated_exact_null_distribution(d):
    assert wilcoxon_p(d) == pytest.approx(_exact_wilcoxon_p(d), rel=1e-12)


def test_wilcoxon_p_drops_zero_differences_and_is_one_without_any():
    d = np.array([-0.3, -1.2, 0.4, -2.0, -0.7, 1.1, -0.05, -3.0])
    assert wilcoxon_p(np.r_[d, 0.0, 0.0]) == pytest.approx(wilcoxon_p(d))
    assert wilcoxon_p(np.zeros(6)) == 1.0


def test_holm_adjusts_known_p_values_in_their_input_order():
    # sorted: 0.005·4 = 0.02, 0.01·3 = 0.03, 0.03·2 = 0.06, then 0.04·1 = 0.04 → raised to 0.06 (monotone)
    assert holm_adjust(np.array([0.01, 0.04, 0.03, 0.005])) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm_adjust(np.array([0.6, 0.2])) == pytest.approx([0.6, 0.4])
    assert holm_adjust(np.array([0.9, 0.5])) == pytest.approx([1.0, 1.0])  # 2·0.5 = 1, then capped
    adjusted = holm_adjust(np.array([np.nan, 0.02, 0.01]))  # NaN leaves m = 2
    assert np.isnan(adjusted[0]) and adjusted[1:] == pytest.approx([0.02, 0.02])


def _values() -> pd.DataFrame:
    """Four trucks × three variants; A best on average, but C wins three of four trucks (one huge error)."""
    index = pd.MultiIndex.from_tuples([("r", f"t{k}") for k in range(4)], names=["run_id", "truck_id"])
    return pd.DataFrame({"A": [1.0, 1.0, 1.0, 1.0], "B": [2.0, 3.0, 2.0, 3.0], "C": [0.5, 0.5, 0.5, 10.0]},
                        index=index)


def test_ranks_means_medians_and_mean_ranks_of_a_hand_made_table():
    table = rank_variants(_values(), n_resamples=2000, seed=1)
    assert list(table.index) == ["A", "B", "C"]  # means 1.0, 2.5, 2.875
    assert table["rank"].tolist() == [1, 2, 3]
    assert table["mean"].tolist() == pytest.approx([1.0, 2.5, 2.875])
    assert table["median"].tolist() == pytest.approx([1.0, 2.5, 0.5])
    # per-truck ranks: t0..t2: C 1, A 2, B 3; t3: A 1, B 2, C 3
    assert table["mean_rank"].tolist() == pytest.approx([(2 + 2 + 2 + 1) / 4, (3 + 3 + 3 + 2) / 4, (1 + 1 + 1 + 3) / 4])
    assert (table["ci_low"] <= table["mean"]).all() and (table["mean"] <= table["ci_high"]).all()
    assert table.loc["A", ["ci_low", "ci_high"]].tolist() == pytest.approx([1.0, 1.0])  # constant: zero width
    assert (table["n_trucks"] == 4).all()


def test_paired_against_the_reference_with_holm_over_the_others():
    values = _values()
    table = paired_against(values, "A", n_resamples=2000, seed=1)
    assert table.loc["A"].isna().all()
    assert table.loc["B", "diff_mean"] == pytest.approx(1.5)
    assert table.loc["C", "diff_mean"] == pytest.approx((-0.5 * 3 + 9.0) / 4)
    assert table.loc[["B", "C"], "n_better"].tolist() == [0, 3]
    assert table.loc["C", "share_better"] == pytest.approx(0.75)
    assert table.loc["C", "sign_test_p"] == pytest.approx(sign_test_p(3, 1))
    assert table.loc["B", "wilcoxon_p"] == pytest.approx(_exact_wilcoxon_p(values["B"].to_numpy() - 1.0))
    others = table.loc[["B", "C"]]
    for test in ("wilcoxon_p", "sign_test_p"):
        np.testing.assert_allclose(others[f"{test}_holm"], holm_adjust(others[test].to_numpy()))
    assert (table["diff_ci_low"].dropna() <= table["diff_mean"].dropna()).all()
    with pytest.raises(ValueError, match="unknown reference 'D'; available: A, B, C"):
        paired_against(values, "D")


def _summary() -> pd.DataFrame:
    """Two runs, three trucks; slope A, B, C and mass M, N (N not scored on one truck); true mass 10 t or 20 t."""
    rows = []
    for run, truck, mass in (("r1", "t0", 10_000.0), ("r1", "t1", 20_000.0), ("r2", "t0", 20_000.0)):
        for name, rmse, bias in (("A", 1.0, -0.5), ("B", 2.0, 0.1), ("C", 0.5, 0.2)):
            rows.append({"run_id": run, "truck_id": truck, "estimator": name, "quantity": "slope", "rmse": rmse,
                         "bias": bias, "mass_true_kg": mass})
        for name, rmse, bias in (("M", 1000.0, -800.0), ("N", np.nan if truck == "t1" else 500.0, 100.0)):
            rows.append({"run_id": run, "truck_id": truck, "estimator": name, "quantity": "mass", "rmse": rmse,
                         "bias": bias, "mass_true_kg": mass})
    return pd.DataFrame(rows)


def test_truck_values_are_percent_of_the_true_mass_absolute_where_signed_and_complete_cases_only():
    summary = _summary()
    mass = truck_values(summary, "mass", "rmse")
    assert list(mass.index) == [("r1", "t0"), ("r2", "t0")]  # N has no value on r1/t1
    assert mass["M"].tolist() == pytest.approx([10.0, 5.0]) and mass["N"].tolist() == pytest.approx([5.0, 2.5])
    assert truck_values(summary, "mass", "abs_bias", ["M"])["M"].tolist() == pytest.approx([8.0, 4.0, 4.0])
    assert truck_values(summary, "slope", "abs_bias")["A"].tolist() == pytest.approx([0.5, 0.5, 0.5])
    with pytest.raises(ValueError,
                       match=f"unknown metric 'rms' for compare; available: {', '.join(metrics_of('compare'))}"):
        truck_values(summary, "slope", "rms")
    with pytest.raises(ValueError, match="unknown estimator 'M' for slope; available: A, B, C"):
        truck_values(summary, "slope", "rmse", ["A", "M"])


def test_compare_variants_long_table_default_and_given_reference_and_bad_input():
    summary = _summary()
    result = compare_variants(summary, n_resamples=500)
    assert list(result.table.columns) == TABLE_COLUMNS
    assert result.table[["quantity", "estimator"]].values.tolist() == [
        ["slope", "C"], ["slope", "A"], ["slope", "B"], ["mass", "N"], ["mass", "M"]]
    assert set(result.table.loc[result.table["quantity"] == "slope", "reference"]) == {"C"}
    assert result.dropped == {"slope": 0, "mass": 1} and result.n_runs == 2
    assert list(result.values[("slope", "rmse")].columns) == ["C", "A", "B"]
    given = compare_variants(summary, reference="B", n_resamples=500)
    slope = given.rows("slope", "rmse")
    assert set(slope["reference"]) == {"B"} and slope.loc["A", "diff_mean"] == pytest.approx(-1.0)
    assert set(given.rows("mass", "rmse")["reference"]) == {"N"}  # B has no mass: that quantity's best
    assert list(dict.fromkeys(compare_variants(summary, estimators=["A", "B"]).table["quantity"])) == ["slope"]
    with pytest.raises(ValueError, match="estimators A, M share no quantity; estimators per quantity: "
                                         "slope: A, B, C; mass: M, N"):
        compare_variants(summary, estimators=["A", "M"])
    with pytest.raises(ValueError, match="unknown reference 'Z' for slope, mass; available: A, B, C, M, N"):
        compare_variants(summary, reference="Z")
    with pytest.raises(ValueError, match="unknown quantity 'speed'; available: slope, mass"):
        compare_variants(summary, quantities=["speed"])
    with pytest.raises(ValueError, match="unknown metric 'x'"):
        compare_variants(summary, metrics=("rmse", "x"))


# --------------------------------------------------------------------------- two tiny real runs


def _run(tmp_path_factory, seed: int) -> Path:
    doc = {"name": "compare", "seed": seed, "run": {"duration_s": 60.0}, "fleet": {"n_trucks": 4}, "faults": "paper",
           "scoring": {"warmup_s": 10.0, "converged_window_s": 10.0}}
    run_dir = tmp_path_factory.mktemp(f"compare{seed}") / "run"
    run_experiment(parse_experiment(doc, "compare.toml", Path.cwd()), run_dir, progress=False)
    return run_dir


@pytest.fixture(scope="session")
def two_runs(tmp_path_factory) -> list[Path]:
    """The same four-truck, one-minute experiment with seeds 8 and 9."""
    return [_run(tmp_path_factory, 8), _run(tmp_path_factory, 9)]


@pytest.mark.sumo
def test_pooled_runs_pair_every_truck_with_the_runs_own_summaries(two_runs):
    c = compare_runs(two_runs, "mffrls_offset", "ffrls", "mass")
    written = pd.concat([load_summary(d) for d in two_runs])
    written = written[written["quantity"] == "mass"].pivot_table(
        index=["run_id", "truck_id"], columns="estimator", values="rmse_pct")
    assert len(c.pairs) == 8 and c.result.n_trucks_ == 8 and c.n_runs == 2
    expected = written.loc[list(zip(c.pairs["run_id"], c.pairs["truck_id"]))]
    np.testing.assert_allclose(c.pairs["rmse_a"], expected["mffrls_offset"], rtol=1e-12)
    np.testing.assert_allclose(c.pairs["rmse_b"], expected["ffrls"], rtol=1e-12)
    d = expected["mffrls_offset"].to_numpy() - expected["ffrls"].to_numpy()
    assert c.result.mean_difference_ == pytest.approx(d.mean())
    assert c.result.n_a_better_ == np.sum(d < 0)
    assert c.result.sign_test_p_ == pytest.approx(sign_test_p(int(np.sum(d < 0)), int(np.sum(d > 0))))


@pytest.mark.sumo
def test_compare_refuses_a_run_given_twice_and_the_same_estimator_twice(two_runs):
    with pytest.raises(ValueError, match=r"given more than once: .* of run compare-"):
        compare_runs([two_runs[0], two_runs[0]], "imm_ckf", "ckf_kinematic")
    with pytest.raises(ValueError, match="got 'imm_ckf' twice"):
        compare_runs(two_runs, "imm_ckf", "imm_ckf")


@pytest.mark.sumo
def test_cli_compare_prints_the_comparison_and_exits_2_on_bad_input(two_runs, capsys, tmp_path):
    args = ["compare", *map(str, two_runs), "--estimators", "imm_ckf", "ckf_kinematic", "--seed", "4"]
    assert main([*args, "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    expected = format_comparison(compare_runs(two_runs, "imm_ckf", "ckf_kinematic", "slope",
                                              PairedComparison(seed=4)))
    assert printed.startswith(expected + "\n") and "8 trucks from 2 run(s)" in printed
    assert (tmp_path / "comparison.csv").is_file()
    assert main(["compare", str(two_runs[0]), "--estimators", "imm_ckf", "mffrls", "--quantity", "slope"]) == 2
    assert "unknown estimator 'mffrls' for slope; available: " in capsys.readouterr().err
    assert main(["compare", str(two_runs[0].parent / "nowhere"), "--estimators", "imm_ckf", "ekf_kinematic"]) == 2
    assert f"{SUMMARY_FILE}: not found" in capsys.readouterr().err


@pytest.mark.sumo
def test_a_batch_directory_stands_for_all_its_runs_and_a_run_inside_it_counts_as_given_twice(two_runs, tmp_path):
    batch = tmp_path / "batch"
    batch.mkdir()
    write_summary(batch, pd.concat([load_summary(d) for d in two_runs]))
    pooled = compare_variants(pooled_summary([batch]), seed=2)
    separate = compare_variants(pooled_summary(two_runs), seed=2)
    pd.testing.assert_frame_equal(pooled.table, separate.table)
    assert pooled.n_runs == 2
    with pytest.raises(ValueError, match=r"given more than once: .* of run compare-"):
        pooled_summary([batch, two_runs[1]])


@pytest.mark.sumo
def test_run_compare_writes_csv_markdown_and_figures_to_out(two_runs, tmp_path):
    _result, written = run_compare(two_runs, metrics=("rmse", "p95_abs_error"), out_dir=tmp_path, seed=3)
    names = [p.name for p in written]
    assert names == ["comparison.csv", "comparison.md", "comparison_slope_rmse.png",
                     "comparison_slope_p95_abs_error.png", "comparison_mass_rmse.png",
                     "comparison_mass_p95_abs_error.png"]
    csv = pd.read_csv(tmp_path / "comparison.csv")
    assert list(csv.columns) == TABLE_COLUMNS
    assert set(csv["metric"]) == {"rmse", "p95_abs_error"} and set(csv["quantity"]) == {"slope", "mass"}
    # the trucks of both runs that every variant of the quantity estimates (paired; shift_mass has no estimate
    # on a truck that saw too few transients in the minute)
    written_summary = pd.concat([load_summary(d) for d in two_runs])
    per_truck = written_summary.groupby(["quantity", "run_id", "truck_id"])["estimator"].nunique()
    variants = written_summary.groupby("quantity")["estimator"].nunique()
    complete = per_truck == variants.reindex(per_truck.index.get_level_values(0)).to_numpy()
    paired = complete.groupby("quantity").sum()
    assert (csv["n_trucks"].to_numpy() == paired.loc[csv["quantity"]].to_numpy()).all()
    assert paired["slope"] == 8 and paired["mass"] >= 6
    # the CSV's mean is the mean of the per-truck metric read from the runs' own summaries, over those trucks
    mass = written_summary[(written_summary["quantity"] == "mass") & (written_summary["estimator"] == "ffrls")]
    mass = mass[complete.loc["mass"].reindex(pd.MultiIndex.from_frame(mass[["run_id", "truck_id"]])).to_numpy()]
    row = csv[(csv["quantity"] == "mass") & (csv["metric"] == "rmse") & (csv["estimator"] == "ffrls")].iloc[0]
    assert row["mean"] == pytest.approx(mass["rmse_pct"].mean(), rel=1e-9)
    markdown = (tmp_path / "comparison.md").read_text()
    assert markdown.count("\n| estimator | rank | mean rank |") == 4
    for path in written[2:]:
        assert path.stat().st_size > 10_000 and f"]({path.name})" in markdown
    assert not list(tmp_path.glob(".*tmp*"))


@pytest.mark.sumo
def test_cli_compare_of_every_variant_writes_to_the_first_run_by_default_and_names_bad_metrics(two_runs, capsys,
                                                                                              tmp_path):
    out = two_runs[0]
    assert main(["compare", *map(str, two_runs), "--quantity", "mass", "--reference", "ffrls"]) == 0
    printed = capsys.readouterr().out
    assert "## mass: RMSE per truck [% of true mass]" in printed and f"wrote {out / 'comparison.csv'}" in printed
    csv = pd.read_csv(out / "comparison.csv")
    assert set(csv["reference"]) == {"ffrls"} and set(csv["quantity"]) == {"mass"}
    assert main(["compare", str(two_runs[0]), "--metric", "rmse", "median_error"]) == 2
    assert (f"{two_runs[0]}: unknown metric 'median_error' for compare; available: rmse, abs_bias, p95_abs_error, "
            "max_abs_error, abs_final_error") in capsys.readouterr().err
    assert main(["compare", str(two_runs[0]), "--metric", "bias"]) == 2  # signed: compare takes |bias|
    assert ("unknown metric 'bias' for compare (a metric of summary, scores, conditions, map, estimate); available: "
            "rmse, abs_bias") in capsys.readouterr().err
    assert main(["compare", str(two_runs[0]), "--reference", "nobody", "--out", str(tmp_path)]) == 2
    assert "unknown reference 'nobody'" in capsys.readouterr().err


@pytest.mark.sumo
def test_a_replay_pairs_its_new_variants_with_the_recorded_ones_on_the_same_trucks(two_runs, tmp_path):
    faster = VariantSpec("ckf_kinematic_fast", "ckf_kinematic", {"process_noise": [0.95, 1e-3]})
    replay = replay_run(two_runs[0], [faster], tmp_path / "replay").out_dir
    c = compare_runs([two_runs[0], replay], "ckf_kinematic_fast", "ckf_kinematic")
    recorded = load_summary(two_runs[0])
    assert c.result.n_trucks_ == recorded["truck_id"].nunique() == 4
    assert set(c.pairs["run_id"]) == set(recorded["run_id"])
    same_name = replay_run(two_runs[0],
                           [VariantSpec("ckf_kinematic", "ckf_kinematic", {"process_noise": [0.95, 1e-3]})],
                           tmp_path / "renamed_not").out_dir
    with pytest.raises(ValueError, match=r"ckf_kinematic of run compare-.*kept a recorded variant's name"):
        pooled_summary([two_runs[0], same_name])
