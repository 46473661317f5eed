"""Paired comparison of two variants over trucks: mean difference with a bootstrap CI, sign and Wilcoxon tests, Holm.

Trucks are the independent units.  With per-truck metrics x_{a,i}, x_{b,i}
(lower is better) the differences are d_i = x_{a,i} − x_{b,i} (negative: a
is better on truck i):

* mean difference d̄ = Σ d_i / n, with a percentile bootstrap CI
  (d̄*_b = mean of n draws with replacement from {d_i}; CI = [q_{α/2}, q_{1−α/2}],
  :mod:`analysis.metrics.bootstrap`);
* share of trucks where a beats b = #{d_i < 0} / n;
* exact two-sided sign test of "a and b are equally likely to be better":
  ties (d_i = 0) dropped, n' = n₋ + n₊, k = min(n₋, n₊),
  p = min(1, 2 · Σ_{j=0}^{k} C(n', j) / 2^{n'});
* Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, zero differences
  dropped, exact null distribution for n' ≤ 50 without tied |d|, normal
  approximation otherwise; p = 1 when every d_i is 0);
* Holm's step-down correction over m comparisons: with the p-values sorted
  p_(1) ≤ … ≤ p_(m), p̃_(j) = max_{l ≤ j} min(1, (m − l + 1) · p_(l)).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import wilcoxon

from analysis.metrics.bootstrap import bootstrap_ci


def sign_test_p(n_better: int, n_worse: int) -> float:
    """Exact two-sided sign-test p-value: min(1, 2 · Σ_{j≤k} C(n, j) / 2ⁿ), n = n_better + n_worse, k = min.

    Returns 1.0 when n = 0 (no evidence either way).
    """
    if n_better < 0 or n_worse < 0:
        raise ValueError(f"counts must be >= 0, got n_better = {n_better!r}, n_worse = {n_worse!r}")
    n = n_better + n_worse
    tail = sum(math.comb(n, j) for j in range(min(n_better, n_worse) + 1))
    return min(1.0, 2.0 * tail / 2**n)


def wilcoxon_p(differences: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (zeros dropped; 1.0 if all are zero)."""
    d = np.asarray(differences, dtype=float)
    if not np.any(d != 0):
        return 1.0
    return float(wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def holm_adjust(p_values: np.ndarray) -> np.ndarray:
    """Holm step-down adjusted p-values, in the input order: p̃_(j) = max_{l≤j} min(1, (m − l + 1)·p_(l)).

    NaN entries are left out of m and stay NaN.
    """
    p = np.asarray(p_values, dtype=float)
    adjusted = np.full(p.shape, np.nan)
    present = np.flatnonzero(np.isfinite(p))
    order = present[np.argsort(p[present], kind="stable")]
    m = order.size
    adjusted[order] = np.maximum.accumulate(np.minimum(1.0, (m - np.arange(m)) * p[order]))
    return adjusted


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
        Mean per-truck metric of A and of B.
    mean_difference_ : float
        d̄ = mean(x_A − x_B).
    ci_ : tuple of float
        Bootstrap interval of d̄.
    n_a_better_, n_b_better_, n_ties_ : int
    share_a_better_ : float
        n_a_better / n_trucks.
    sign_test_p_, wilcoxon_p_ : float
    """

    def __init__(self, n_resamples: int = 10_000, confidence: float = 0.95, seed: int = 0) -> None:
        if n_resamples < 1:
            raise ValueError(f"n_resamples = {n_resamples!r} must be >= 1")
        if not 0 < confidence < 1:
            raise ValueError(f"confidence = {confidence!r} must be in (0, 1)")
        self.n_resamples = n_resamples
        self.confidence = confidence
        self.seed = seed

    def fit(self, rmse_a: np.ndarray, rmse_b: np.ndarray) -> PairedComparison:
        """Compare paired per-truck metrics (equal-length arrays, one entry per truck, all finite).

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
        self.wilcoxon_p_ = wilcoxon_p(d)
        return self
