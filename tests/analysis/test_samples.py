"""analysis.metrics.samples: pooled accuracy from sufficient statistics, merged over groups of trucks, against numpy;
scored samples read group by group are the rows of the single read."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.metrics.samples import accuracy_sums, accuracy_table, iter_scored, pooled_accuracy, read_scored

VARIANTS = {"s1": ["slope"], "m1": ["mass"]}


def _samples(n: int = 5000, seed: int = 4) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame({"truck_id": rng.choice([f"t{k}" for k in range(6)], n), "bin": rng.choice(["a", "b", "c"], n),
                          "s1.slope_error": rng.normal(0.3, 1.0, n), "m1.mass_error": rng.standard_t(4, n),
                          "s1.p_kinematic": rng.uniform(0.0, 1.0, n)})
    frame.loc[::13, "s1.slope_error"] = np.nan  # no estimate yet: in no metric
    frame.loc[::29, "s1.p_kinematic"] = np.nan
    return frame


def test_accuracy_table_matches_numpy_leaving_nan_errors_out():
    frame = _samples()
    table = accuracy_table(frame, ["bin"], VARIANTS).set_index("bin")
    for label, group in frame.groupby("bin"):
        e = group["s1.slope_error"].to_numpy()
        e = e[np.isfinite(e)]
        assert table.loc[label, "n_samples"] == len(group) and table.loc[label, "n_trucks"] == group["truck_id"].nunique()
        assert table.loc[label, "s1.slope_rmse_deg"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
        assert table.loc[label, "s1.slope_bias_deg"] == pytest.approx(np.mean(e), rel=1e-12)
        assert table.loc[label, "m1.mass_rmse_pct"] == pytest.approx(np.sqrt(np.mean(group["m1.mass_error"] ** 2)))
        assert table.loc[label, "s1.p_kinematic_mean"] == pytest.approx(np.nanmean(group["s1.p_kinematic"]), rel=1e-12)


def test_sums_of_disjoint_truck_groups_merge_to_the_table_of_all_samples():
    frame = _samples()
    groups = [["t0", "t3"], ["t1"], ["t2", "t4", "t5"]]
    sums = [accuracy_sums(frame[frame["truck_id"].isin(g)], ["bin"], VARIANTS) for g in groups]
    merged = pooled_accuracy(sums, ["bin"], VARIANTS)
    pd.testing.assert_frame_equal(merged, accuracy_table(frame, ["bin"], VARIANTS), check_exact=False, rtol=1e-12)
    assert merged["n_trucks"].tolist() == [6, 6, 6]  # disjoint trucks: the counts add up


@pytest.mark.sumo
def test_scored_pieces_are_the_rows_of_the_single_read(tiny_run):
    whole = read_scored(tiny_run, ["edge"], ["imm_ckf", "mffrls"]).steps
    pieces = list(iter_scored(tiny_run, ["edge"], ["imm_ckf", "mffrls"], max_rows=700))
    assert len(pieces) >= 3
    joined = pd.concat([p.steps for p in pieces], ignore_index=True)
    ids = whole["truck_id"].astype(str)
    order = np.argsort(pd.Categorical(ids, categories=list(dict.fromkeys(joined["truck_id"].astype(str)))).codes,
                       kind="stable")
    expected = whole.iloc[order].reset_index(drop=True)
    for column in ("t_s", "imm_ckf.slope_error", "mffrls.mass_error", "load_share"):
        np.testing.assert_array_equal(joined[column].to_numpy(), expected[column].to_numpy())
    assert (joined["truck_id"].astype(str).to_numpy() == expected["truck_id"].astype(str).to_numpy()).all()
    assert all(list(p.steps["truck_class"].cat.categories) == list(whole["truck_class"].cat.categories) for p in pieces)
