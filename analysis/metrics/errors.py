"""The computations behind the metrics of :mod:`analysis.metrics.registry`: per-sample errors → one value per group.

A group is a set of samples (a truck, a truck in one driving condition, an
edge, a whole log); ``by`` lists the grouping keys as for
:meth:`pandas.DataFrame.groupby`.  Every function takes the errors e_k of
one or more columns (one per estimator variant and quantity) and leaves a
NaN error out; :func:`finite` turns a non-finite error (no estimate yet, an
estimate that diverged to ±inf) into NaN first, so it counts in no metric.

The moment metrics (a mean of a per-sample term) are summed per group in row
order by :meth:`analysis.metrics.registry.Metric.per_group`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

#: Quantile of |e| behind ``p95_abs_error`` (linear interpolation between order statistics).
P95_QUANTILE = 0.95


def finite(errors: pd.DataFrame) -> pd.DataFrame:
    """``errors`` with every non-finite value replaced by NaN."""
    return errors.where(np.isfinite(errors.to_numpy(dtype=float)))


def square(errors: pd.DataFrame) -> pd.DataFrame:
    """e², the per-sample term whose mean the RMSE finishes."""
    return errors**2


def identity(values: pd.DataFrame) -> pd.DataFrame:
    """e itself, the per-sample term of the bias (and the finish of a plain mean)."""
    return values


def p95_abs(errors: pd.DataFrame, by: list) -> pd.DataFrame:
    """P95 of |e| per group (:data:`P95_QUANTILE`, linear interpolation)."""
    return errors.abs().groupby(by, observed=True).quantile(P95_QUANTILE)


def max_abs(errors: pd.DataFrame, by: list) -> pd.DataFrame:
    """max |e| per group."""
    return errors.abs().groupby(by, observed=True).max()


def last(errors: pd.DataFrame, by: list) -> pd.DataFrame:
    """The error of the group's last sample (in row order) that has one."""
    return errors.groupby(by, observed=True).last()


def count(errors: pd.DataFrame, by: list) -> pd.DataFrame:
    """n per group: the samples with an error."""
    return errors.groupby(by, observed=True).count()


def settling_times(t_s: np.ndarray, truck_ids: np.ndarray, rel_error: np.ndarray, tolerance: float) -> pd.Series:
    """Per truck: the time from its first recorded sample until |relative error| enters the band for good.

    With the truck's recorded samples k at times t_k (in any order), the
    departure t_0 = min t_k and the last sample outside the band
    k* = argmax { t_k : ¬(|r_k| ≤ tol) } (a NaN error counts as outside),

        t_conv = min { t_k : t_k > t_k* } − t_0,

    i.e. the last time outside plus one recorded step; 0 when no sample is
    outside, NaN when the last sample is (the error never settles).

    Parameters
    ----------
    t_s, truck_ids, rel_error : array
        Sample times (s), truck ids and relative errors (x̂ − x)/x, one per sample.
    tolerance : float
        Half-width of the band (0.05 = ±5 %).

    Returns
    -------
    Series
        t_conv in seconds, indexed by truck id.
    """
    t = np.asarray(t_s, dtype=float)
    inside = np.abs(np.asarray(rel_error, dtype=float)) <= tolerance
    last_outside = pd.Series(np.where(inside, -np.inf, t)).groupby(truck_ids, observed=True).transform("max")
    after = pd.Series(np.where(t > last_outside.to_numpy(), t, np.nan))
    return after.groupby(truck_ids, observed=True).min() - pd.Series(t).groupby(truck_ids, observed=True).min()


def settled(tolerance: float):
    """The ``over_time`` of a settling metric: :func:`settling_times` into ±``tolerance`` over every recorded
    sample of the truck, the warm-up included."""
    def over_time(t_s: np.ndarray, truck_ids, rel_error: np.ndarray, scored: np.ndarray, scoring: dict) -> pd.Series:
        return settling_times(t_s, truck_ids, rel_error, tolerance)
    return over_time


def converged(t_s: np.ndarray, truck_ids, rel_error: np.ndarray, scored: np.ndarray, scoring: dict) -> pd.Series:
    """Per truck: |relative error| ≤ tolerance at every scored sample of its last W seconds.

    Over the scored samples k (``scored``) of a truck with last time t_last,
    the window is t_k ≥ t_last − W (W = ``scoring["converged_window_s"]``,
    tolerance ``scoring["converged_tolerance"]``); a NaN error counts as outside.
    """
    t, ids, rel = np.asarray(t_s, dtype=float)[scored], truck_ids[scored], np.asarray(rel_error)[scored]
    last_t = pd.Series(t).groupby(ids, observed=True).transform("max").to_numpy()
    in_window = t >= last_t - scoring["converged_window_s"]
    ok = pd.Series(np.abs(rel) <= scoring["converged_tolerance"])[in_window]
    return ok.groupby(ids[in_window], observed=True).all()
