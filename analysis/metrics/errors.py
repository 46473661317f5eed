"""The computations behind the metrics of :mod:`analysis.metrics.registry`: per-sample errors → one value per group.

A group is a set of samples (a truck, a truck in one driving condition, an
edge, a whole log); ``groups`` numbers every sample's group
(:class:`analysis.metrics.group_means.Groups`, shared by every metric of the
same grouping).  Every function takes the errors e_k of one or more columns
(one per estimator variant and quantity) and leaves a NaN error out;
:func:`finite` turns a non-finite error (no estimate yet, an estimate that
diverged to ±inf) into NaN first, so it counts in no metric.

The moment metrics (a mean of a per-sample term) are summed per group in row
order by :meth:`analysis.metrics.registry.Metric.per_group`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.metrics.group_means import Groups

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


class ErrorColumns:
    """Per-sample errors of one or more columns, made finite once (:func:`finite`), with |e| and each column's rows
    sorted by |e|: computed once and read by the metrics of every grouping of the same samples.

    Parameters
    ----------
    errors : DataFrame
        One column per (variant, quantity) (any column index), one row per sample.
    """

    def __init__(self, errors: pd.DataFrame) -> None:
        self.values = finite(errors)
        self._abs: pd.DataFrame | None = None
        self._abs_order: np.ndarray | None = None

    @property
    def abs(self) -> pd.DataFrame:
        """|e|."""
        if self._abs is None:
            self._abs = self.values.abs()
        return self._abs

    @property
    def abs_order(self) -> np.ndarray:
        """Per column, the rows in order of |e| (rows × columns; NaN last)."""
        if self._abs_order is None:
            self._abs_order = np.argsort(self.abs.to_numpy(dtype=float), axis=0)
        return self._abs_order


def p95_abs(errors: ErrorColumns, groups: Groups) -> pd.DataFrame:
    """P95 of |e| per group (:data:`P95_QUANTILE`, linear interpolation)."""
    return groups.quantiles(errors.abs, P95_QUANTILE, errors.abs_order)


def max_abs(errors: ErrorColumns, groups: Groups) -> pd.DataFrame:
    """max |e| per group."""
    return groups.maxima(errors.abs)


def last(errors: ErrorColumns, groups: Groups) -> pd.DataFrame:
    """The error of the group's last sample (in row order) that has one."""
    return groups.lasts(errors.values)


def count(errors: ErrorColumns, groups: Groups) -> pd.DataFrame:
    """n per group: the samples with an error."""
    return groups.counts(errors.values)


def settling_times(t_s: np.ndarray, truck_ids, rel_error: np.ndarray, tolerance: float) -> pd.Series:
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
        Sample times (s), truck ids (or their :class:`analysis.metrics.group_means.Groups`) and relative
        errors (x̂ − x)/x, one per sample.
    tolerance : float
        Half-width of the band (0.05 = ±5 %).

    Returns
    -------
    Series
        t_conv in seconds, indexed by truck id.
    """
    trucks = truck_ids if isinstance(truck_ids, Groups) else Groups([truck_ids])
    t = np.asarray(t_s, dtype=float)
    inside = np.abs(np.asarray(rel_error, dtype=float)) <= tolerance
    last_outside = _per_row(trucks, trucks.maxima(np.where(inside, -np.inf, t)))
    after = np.where(t > last_outside, t, np.nan)
    return pd.Series(_minima(trucks, after) - _minima(trucks, t), index=trucks.index)


def _per_row(groups: Groups, table: pd.DataFrame) -> np.ndarray:
    """The one-column ``table`` of per-group values, taken at every row's group (NaN for a row without one)."""
    values = table.to_numpy()[:, 0]
    return np.where(groups.ids >= 0, values[np.maximum(groups.ids, 0)], np.nan)


def _minima(groups: Groups, values: np.ndarray) -> np.ndarray:
    """min per group of per-row ``values`` (NaN left out), as −max(−x)."""
    return -groups.maxima(-values).to_numpy()[:, 0]


def settled(tolerance: float):
    """The ``over_time`` of a settling metric: :func:`settling_times` into ±``tolerance`` over every recorded
    sample of the truck, the warm-up included."""
    def over_time(t_s: np.ndarray, truck_ids, rel_error: np.ndarray, scored: np.ndarray, scoring: dict) -> pd.Series:
        return settling_times(t_s, truck_ids, rel_error, tolerance)
    return over_time


def converged(t_s: np.ndarray, truck_ids, rel_error: np.ndarray, scored: np.ndarray, scoring: dict) -> pd.Series:
    """Per truck with scored samples: |relative error| ≤ tolerance at every scored sample of its last W seconds.

    Over the scored samples k (``scored``) of a truck with last time t_last,
    the window is t_k ≥ t_last − W (W = ``scoring["converged_window_s"]``,
    tolerance ``scoring["converged_tolerance"]``); a NaN error counts as outside.
    ``truck_ids`` may be their :class:`analysis.metrics.group_means.Groups`.
    """
    trucks = truck_ids if isinstance(truck_ids, Groups) else Groups([truck_ids])
    t = np.asarray(t_s, dtype=float)
    last_t = _per_row(trucks, trucks.maxima(np.where(scored, t, np.nan)))
    in_window = scored & (t >= last_t - scoring["converged_window_s"])
    outside = in_window & ~(np.abs(np.asarray(rel_error)) <= scoring["converged_tolerance"])
    windowed = trucks.ids >= 0
    n_window = np.bincount(trucks.ids[windowed & in_window], minlength=trucks.size)
    n_outside = np.bincount(trucks.ids[windowed & outside], minlength=trucks.size)
    return pd.Series(n_outside == 0, index=trucks.index)[n_window > 0]
