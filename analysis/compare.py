"""Variant against variant: a paired per-truck comparison of two estimators.

Trucks are the independent units (samples of one truck are strongly
correlated).  For every truck i scored for both variants A and B (the per-truck
RMSE of :mod:`analysis.summary`: degrees for slope, percent of the true mass
for mass) the paired difference is d_i = RMSE_A,i − RMSE_B,i (negative: A
is better).  Over the n trucks:

* mean difference d̄ = Σ d_i / n, with a percentile bootstrap confidence
  interval: d̄*_b = mean of n draws with replacement from {d_i}, b = 1…B;
  CI = [q_{α/2}, q_{1−α/2}] of {d̄*_b};
* share of trucks where A beats B = #{d_i < 0} / n;
* exact two-sided sign test of "A and B are equally likely to be better":
  ties (d_i = 0) dropped, n' = n₋ + n₊, k = min(n₋, n₊),
  p = min(1, 2 · Σ_{j=0}^{k} C(n', j) / 2^{n'}).

Several run directories pool their trucks (a truck is keyed by run and truck id).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.bootstrap import bootstrap_ci
from analysis.summary import summarize_run

#: Per-truck metric compared, and its unit, per quantity.
COMPARED_METRIC = {"slope": ("rmse", "deg"), "mass": ("rmse_pct", "% of true mass")}


def sign_test_p(n_better: int, n_worse: int) -> float:
    """Exact two-sided sign-test p-value: min(1, 2 · Σ_{j≤k} C(n, j) / 2ⁿ), n = n_better + n_worse, k = min.

    Returns 1.0 when n = 0 (no evidence either way).
    """
    if n_better < 0 or n_worse < 0:
        raise ValueError(f"counts must be >= 0, got n_better = {n_better!r}, n_worse = {n_worse!r}")
    n = n_better + n_worse
    tail = sum(math.comb(n, j) for j in range(min(n_better, n_worse) + 1))
    return min(1.0, 2.0 * tail / 2**n)


class PairedComparison:
    """Paired comparison of two variants over trucks (formulas in the module docstring).

    Parameters
    ----------
    n_resamples : int
        Bootstrap resamples B.
    confidence : float
        Confidence level 1 − α of the interval.
    seed : int
        Seed of the bootstrap's generator (same seed, same interval).

    Attributes
    ----------
    n_trucks_ : int
    mean_a_, mean_b_ : float
        Mean per-truck RMSE of A and of B.
    mean_difference_ : float
        d̄ = mean(RMSE_A − RMSE_B).
    ci_ : tuple of float
        Bootstrap interval of d̄.
    n_a_better_, n_b_better_, n_ties_ : int
    share_a_better_ : float
        n_a_better / n_trucks.
    sign_test_p_ : float
    """

    def __init__(self, n_resamples: int = 10_000, confidence: float = 0.95, seed: int = 0) -> None:
        if n_resamples < 1:
            raise ValueError(f"n_resamples = {n_resamples!r} must be >= 1")
        if not 0 < confidence < 1:
            raise ValueError(f"confidence = {confidence!r} must be in (0, 1)")
        self.n_resamples = n_resamples
        self.confidence = confidence
        self.seed = seed

    def fit(self, rmse_a: np.ndarray, rmse_b: np.ndarray) -> "PairedComparison":
        """Compare paired per-truck RMSEs (equal-length arrays, one entry per truck, all finite).

        Raises
        ------
        ValueError
            Lengths differ, no trucks, or a non-finite value.
        """
        a, b = np.asarray(rmse_a, dtype=float), np.asarray(rmse_b, dtype=float)
        if a.shape != b.shape or a.ndim != 1 or a.size == 0:
            raise ValueError(f"need two equal-length non-empty 1-D arrays, got shapes {a.shape} and {b.shape}")
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise ValueError("per-truck RMSEs must be finite")
        d = a - b
        self.n_trucks_ = d.size
        self.mean_a_, self.mean_b_ = float(a.mean()), float(b.mean())
        self.mean_difference_ = float(d.mean())
        self.ci_ = bootstrap_ci(d, self.n_resamples, self.confidence, self.seed)
        self.n_a_better_, self.n_b_better_ = int(np.sum(d < 0)), int(np.sum(d > 0))
        self.n_ties_ = d.size - self.n_a_better_ - self.n_b_better_
        self.share_a_better_ = self.n_a_better_ / d.size
        self.sign_test_p_ = sign_test_p(self.n_a_better_, self.n_b_better_)
        return self


def paired_rmse(summary: pd.DataFrame, a: str, b: str, quantity: str) -> pd.DataFrame:
    """Per-truck RMSE of A and B from a summary table (:func:`analysis.summary.summarize_run`, several runs allowed).

    Returns
    -------
    DataFrame
        Columns run_id, truck_id, rmse_a, rmse_b: the trucks scored (finite
        metric) for both, sorted by run and truck.

    Raises
    ------
    ValueError
        Unknown quantity, or A or B has no ``quantity`` rows (the message
        lists the estimators that have).
    """
    if quantity not in COMPARED_METRIC:
        raise ValueError(f"quantity = {quantity!r}: expected one of {', '.join(COMPARED_METRIC)}")
    metric, _unit = COMPARED_METRIC[quantity]
    rows = summary[summary["quantity"] == quantity]
    have = list(dict.fromkeys(rows["estimator"]))
    for name in (a, b):
        if name not in have:
            raise ValueError(f"estimator {name!r} has no {quantity} estimate; estimators with {quantity}: "
                             f"{', '.join(have) or 'none'}")
    keyed = rows.set_index(["run_id", "truck_id", "estimator"])[metric].unstack("estimator")[[a, b]]
    paired = keyed.dropna().rename(columns={a: "rmse_a", b: "rmse_b"}).sort_index().reset_index()
    paired.columns.name = None
    return paired


def pooled_summary(run_dirs: list[str | Path]) -> pd.DataFrame:
    """The per-truck summaries of several runs, one after the other.

    Raises
    ------
    ValueError
        The same run (run id) given twice: its trucks would be counted twice.
    FileNotFoundError
        A directory that is not a run directory.
    """
    summaries = [summarize_run(Path(d)) for d in run_dirs]
    ids = [s["run_id"].iloc[0] if len(s) else str(d) for s, d in zip(summaries, run_dirs)]
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    if repeated:
        raise ValueError(f"run(s) given more than once: {', '.join(repeated)} "
                         f"(run dirs {', '.join(map(str, run_dirs))})")
    return pd.concat(summaries, ignore_index=True)


@dataclass(frozen=True)
class Comparison:
    """What ``massgrade compare`` reports: the variants, the quantity, the pairs and the fitted comparison."""

    a: str
    b: str
    quantity: str
    unit: str
    n_runs: int
    pairs: pd.DataFrame
    result: PairedComparison


def compare_runs(
    run_dirs: list[str | Path], a: str, b: str, quantity: str = "slope", comparison: PairedComparison | None = None
) -> Comparison:
    """Pool the trucks of ``run_dirs`` and compare variant ``a`` against ``b`` on ``quantity``.

    Raises
    ------
    ValueError
        A and B are the same, unknown estimator or quantity, a run given twice,
        or no truck scored for both.
    """
    if a == b:
        raise ValueError(f"compare two different estimators (got {a!r} twice)")
    pairs = paired_rmse(pooled_summary(run_dirs), a, b, quantity)
    if pairs.empty:
        raise ValueError(f"no truck in {', '.join(map(str, run_dirs))} has a scored {quantity} RMSE for both "
                         f"{a!r} and {b!r}")
    fitted = (comparison or PairedComparison()).fit(pairs["rmse_a"].to_numpy(), pairs["rmse_b"].to_numpy())
    return Comparison(a, b, quantity, COMPARED_METRIC[quantity][1], len(run_dirs), pairs, fitted)


def format_comparison(c: Comparison) -> str:
    """The comparison as a few lines of text."""
    r = c.result
    level = f"{r.confidence:.0%}"
    return "\n".join([
        f"{c.a} (A) vs {c.b} (B), {c.quantity} RMSE per truck [{c.unit}], {r.n_trucks_} trucks from {c.n_runs} run(s)",
        f"  mean RMSE            A {r.mean_a_:.4g}   B {r.mean_b_:.4g}",
        f"  mean A − B           {r.mean_difference_:+.4g}   bootstrap {level} CI [{r.ci_[0]:+.4g}, {r.ci_[1]:+.4g}]"
        f"  ({r.n_resamples} resamples, seed {r.seed})",
        f"  A better on          {r.n_a_better_} of {r.n_trucks_} trucks ({r.share_a_better_:.0%}); "
        f"B better on {r.n_b_better_}, ties {r.n_ties_}",
        f"  sign test (2-sided)  p = {r.sign_test_p_:.3g}",
    ])
