"""Per-truck metric tables of the variants, their ranking over trucks, and every variant paired against a reference.

A per-truck **metric** x_{v,i} of variant v on truck i comes from the run's
summary (:mod:`analysis.metrics.summary`): a metric the compare command
offers (:data:`analysis.metrics.registry.COMMAND_METRICS`, lower is better)
on the registry's relative scale — degrees for slope, percent of the truck's
true mass for mass (x = 100 · value_kg / m_i, so light and heavy trucks
weigh alike; for ``rmse`` this is the summary's ``rmse_pct``).  Only trucks
scored for every compared variant enter (complete cases: the same trucks,
the same sensor noise).

Per variant over its n trucks (:func:`rank_variants`):

* mean x̄_v with a percentile bootstrap CI (:mod:`analysis.metrics.bootstrap`), median;
* ``rank``: 1 = the lowest mean;
* ``mean_rank``: on each truck the variants are ranked 1…k (ties share their
  average rank), and the ranks averaged over trucks — robust to one truck
  with a huge error.

Paired against a reference variant r (:func:`paired_against`): the tests of
:mod:`analysis.compare.paired` on d_i = x_{v,i} − x_{r,i}, Holm over the
k − 1 comparisons of one (quantity, metric).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.rundir import UNIT_COLUMNS
from analysis.compare.paired import PairedComparison, holm_adjust
from analysis.metrics.bootstrap import bootstrap_ci
from analysis.metrics.registry import ERROR_UNITS, check_metric

#: Unit of every per-truck metric, per quantity (the registry's relative scale), in table order.
METRIC_UNITS = ERROR_UNITS["relative"]


def require(kind: str, name: str, available: list[str], context: str = "") -> None:
    """Raise ValueError ``unknown <kind> <name><context>; available: ...`` unless ``name`` is in ``available``."""
    if name not in available:
        raise ValueError(f"unknown {kind} {name!r}{context}; available: {', '.join(available) or 'none'}")


def variants_of(summary: pd.DataFrame, quantity: str) -> list[str]:
    """The estimators with ``quantity`` rows in ``summary``, in the summary's order."""
    return list(dict.fromkeys(summary.loc[summary["quantity"] == quantity, "estimator"]))


def truck_values(summary: pd.DataFrame, quantity: str, metric: str = "rmse",
                 estimators: list[str] | None = None) -> pd.DataFrame:
    """The per-truck metric of each variant (module docstring), complete cases only.

    Parameters
    ----------
    summary : DataFrame
        Summary rows (:func:`analysis.compare.compare.pooled_summary`).
    quantity : {"slope", "mass"}
    metric : str
        A metric the compare command offers (:func:`analysis.metrics.registry.check_metric`).
    estimators : list of str, optional
        Variants (default: every variant of ``quantity``).

    Returns
    -------
    DataFrame
        Index (run_id, truck_id, trip), sorted; one column per variant; only the
        trucks with a finite value for every variant.

    Raises
    ------
    ValueError
        Unknown quantity, metric or estimator (the message lists what is available).
    """
    require("quantity", quantity, list(METRIC_UNITS))
    spec = check_metric(metric, "compare")
    have = variants_of(summary, quantity)
    names = list(dict.fromkeys(estimators)) if estimators is not None else have
    for name in names:
        require("estimator", name, have, f" for {quantity}")
    rows = summary[(summary["quantity"] == quantity) & summary["estimator"].isin(names)]
    units = [c for c in UNIT_COLUMNS if c in rows.columns]   # a summary before trips existed has no trip column
    keyed = rows[[*units, "estimator"]].assign(value=spec.of_trucks(rows, quantity, "relative"))
    wide = keyed.pivot(index=units, columns="estimator", values="value")[names]
    wide.columns.name = None
    return wide[np.isfinite(wide.to_numpy()).all(axis=1)].sort_index()


def rank_variants(values: pd.DataFrame, n_resamples: int = 10_000, confidence: float = 0.95,
                  seed: int = 0) -> pd.DataFrame:
    """Per variant: n_trucks, mean with bootstrap CI, median, rank and mean rank (module docstring).

    Parameters
    ----------
    values : DataFrame
        Trucks × variants (:func:`truck_values`), at least one truck.

    Returns
    -------
    DataFrame
        Index estimator, sorted by rank (then mean rank); columns n_trucks,
        mean, ci_low, ci_high, median, rank, mean_rank.
    """
    if values.empty:
        raise ValueError("no truck is scored for every compared variant")
    x = values.to_numpy(dtype=float)
    cis = np.array([bootstrap_ci(x[:, j], n_resamples, confidence, seed) for j in range(x.shape[1])])
    table = pd.DataFrame({
        "n_trucks": len(values),
        "mean": x.mean(axis=0),
        "ci_low": cis[:, 0],
        "ci_high": cis[:, 1],
        "median": np.median(x, axis=0),
        "mean_rank": values.rank(axis=1, method="average").mean(axis=0).to_numpy(),
    }, index=pd.Index(values.columns, name="estimator"))
    table.insert(5, "rank", table["mean"].rank(method="min").astype(np.int64))
    return table.sort_values(["rank", "mean_rank"], kind="stable")


def paired_against(values: pd.DataFrame, reference: str, n_resamples: int = 10_000, confidence: float = 0.95,
                   seed: int = 0) -> pd.DataFrame:
    """Every variant paired against ``reference`` over the trucks, with Holm-adjusted p-values.

    Returns
    -------
    DataFrame
        Index estimator (the columns of ``values``); columns diff_mean,
        diff_ci_low, diff_ci_high, n_better, n_worse, share_better,
        sign_test_p, wilcoxon_p, sign_test_p_holm, wilcoxon_p_holm — NaN on
        the reference's own row; Holm over the other variants.
    """
    require("reference", reference, list(values.columns))
    comparison = PairedComparison(n_resamples, confidence, seed)
    rows = {}
    for name in values.columns:
        if name == reference:
            continue
        c = comparison.fit(values[name].to_numpy(), values[reference].to_numpy())
        rows[name] = {"diff_mean": c.mean_difference_, "diff_ci_low": c.ci_[0], "diff_ci_high": c.ci_[1],
                      "n_better": c.n_a_better_, "n_worse": c.n_b_better_, "share_better": c.share_a_better_,
                      "sign_test_p": c.sign_test_p_, "wilcoxon_p": c.wilcoxon_p_}
    columns = ["diff_mean", "diff_ci_low", "diff_ci_high", "n_better", "n_worse", "share_better",
               "sign_test_p", "wilcoxon_p"]
    table = pd.DataFrame.from_dict(rows, orient="index", columns=columns).reindex(values.columns)
    for test in ("sign_test_p", "wilcoxon_p"):
        table[f"{test}_holm"] = holm_adjust(table[test].to_numpy())
    return table.rename_axis("estimator")
