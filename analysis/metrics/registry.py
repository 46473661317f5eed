"""Every metric of massgrade once: name, unit, definition, how it is computed and which commands offer it.

For an estimator variant and a quantity the error of sample k is
e_k = x̂_k − x_k, on one of two scales (:data:`ERROR_UNITS`):

* **absolute** — in the quantity's unit, mass kg and slope deg: the scale of
  ``summary.parquet``, the fleet scores, ``condition_scores`` and
  ``massgrade estimate``;
* **relative** — mass in percent of the truck's true mass,
  e_k = 100·(m̂_k − m_k)/m_k (:func:`percent_of_truth`), slope still in deg:
  the scale of ``comparison.csv``, ``conditions.csv`` and the maps, on
  which light and heavy trucks weigh alike.

A non-finite error (no estimate yet) counts in no metric.  The metrics of a
group G of n scored samples (a truck, a truck in one driving condition, an
edge, a log) are the :data:`METRICS` entries: each has a ``definition`` (the
equation), a ``unit`` (:data:`ERROR_UNIT` = the scale's unit of the error, or
a fixed unit), and the function computing it from the per-sample errors
(:mod:`analysis.metrics.errors`).  The moment metrics (``rmse``, ``bias``)
also merge exactly across groups through their sufficient statistics
(n, Σ term(e)): value = finish(Σ term / n) (:meth:`Metric.finish_sums`).

:data:`COMMAND_METRICS` lists, in their table order, the metrics each
command writes or accepts (``--metric``); :func:`check_metric` refuses any
other name with one line listing them.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

import numpy as np
import pandas as pd

from analysis.metrics import errors
from analysis.metrics.group_means import Groups, as_groups

#: ``unit`` of a metric in the unit of the error (kg or deg; % of the true mass for mass on the relative scale).
ERROR_UNIT = "error"
#: Unit of the error per scale and quantity, quantities in table order (slope first).
ERROR_UNITS = {"absolute": {"slope": "deg", "mass": "kg"}, "relative": {"slope": "deg", "mass": "% of true mass"}}
#: Unit tag of the relative scale in column names, ``<variant>.<quantity>_<metric>_<tag>``.
UNIT_TAGS = {"mass": "pct", "slope": "deg"}
#: Units of the counts.
COUNT_UNITS = ("samples", "trucks")


def percent_of_truth(values, truth):
    """100 · values / truth: a mass error (or a metric in kg) in percent of the true mass."""
    return 100.0 * values / truth


@dataclass(frozen=True)
class Metric:
    """One metric (module docstring).

    Attributes
    ----------
    name : str
        The name in column names and on the command line.
    label : str
        Words for titles and axis labels.
    definition : str
        The equation over the group's errors e_k, k = 1 … n.
    unit : str
        :data:`ERROR_UNIT`, or a fixed unit (``%``, ``s``, ``share``, a count).
    signed : bool
        The sign carries meaning (a bias); otherwise lower is better.
    term, finish : callable, optional
        A moment metric: value = finish(mean of term(x)) over the group's
        per-sample errors (or 0/1 flags), whose sums of the term merge
        across groups.
    reduce : callable, optional
        An order statistic or a count: (errors, groups) → one value per group and column
        (:class:`analysis.metrics.errors.ErrorColumns`, :class:`analysis.metrics.group_means.Groups`).
    over_time : callable, optional
        (t_s, truck_ids, rel_error, scored, scoring) → one value per truck,
        from the relative mass error (x̂ − x)/x at every recorded sample, the
        mask of the scored ones and the run's ``[scoring]`` table.
    flag : str, optional
        The per-step flag ``<variant>.<flag>`` whose mean (share) the metric is.
    source : str, optional
        The per-truck metric a derived metric is a function of.
    transform : callable, optional
        Of a derived metric: value = transform(value of ``source``).
    relative : bool
        A derived metric in percent of the true mass (mass only).
    across_trucks : str, optional
        Of a derived metric: the statistic over the group's trucks of
        ``source`` per truck in the group (a pandas groupby reduction name).
    """

    name: str
    label: str
    definition: str
    unit: str = ERROR_UNIT
    signed: bool = False
    term: Callable | None = None
    finish: Callable | None = None
    reduce: Callable | None = None
    over_time: Callable | None = None
    flag: str | None = None
    source: str | None = None
    transform: Callable | None = None
    relative: bool = False
    across_trucks: str | None = None

    @property
    def of_errors(self) -> bool:
        """Computed from the per-sample errors of a group (:meth:`per_group`)."""
        return (self.term is not None or self.reduce is not None) and self.flag is None

    @property
    def poolable(self) -> bool:
        """An error metric that merges across groups through its sufficient statistics (n, Σ term)."""
        return self.term is not None and self.flag is None

    def per_group(self, values: pd.DataFrame | errors.ErrorColumns, by: list | Groups) -> pd.DataFrame:
        """One value per group (``by``, sorted; keys or their :class:`analysis.metrics.group_means.Groups`) and
        column of per-sample ``values`` (a DataFrame or its :class:`analysis.metrics.errors.ErrorColumns`;
        non-finite values left out).

        A moment metric sums each group in row order
        (:meth:`analysis.metrics.group_means.Groups.means`); an order
        statistic or a count is its ``reduce``.
        """
        sample = values if isinstance(values, errors.ErrorColumns) else errors.ErrorColumns(values)
        groups = as_groups(by)
        if self.term is not None:
            return self.finish(groups.means(self.term(sample.values)))
        return self.reduce(sample, groups)

    @property
    def commands(self) -> tuple[str, ...]:
        """The commands that offer this metric (:data:`COMMAND_METRICS`)."""
        return tuple(command for command, names in COMMAND_METRICS.items() if self.name in names)

    def unit_for(self, quantity: str, scale: str = "absolute") -> str:
        """The unit of this metric for ``quantity`` on ``scale`` (``"absolute"`` or ``"relative"``)."""
        return ERROR_UNITS[scale][quantity] if self.unit == ERROR_UNIT else self.unit

    def finish_sums(self, term_sum, n):
        """The metric of merged groups from its sufficient statistics: finish(Σ term / n)."""
        return self.finish(term_sum / n)

    def of_trucks(self, table: pd.DataFrame, quantity: str, scale: str = "absolute") -> np.ndarray:
        """This metric of ``quantity`` per row of a per-truck table (the summary) on ``scale``.

        The value is the row's column of this metric, or ``transform`` of
        its ``source`` column; for mass it is in percent of the row's
        ``mass_true_kg`` when the metric is ``relative`` or in the error's
        unit on the relative scale.  A ``relative`` metric is NaN for slope.
        """
        values = table[self.source or self.name].to_numpy(dtype=float)
        if self.transform is not None:
            values = self.transform(values)
        if self.relative and quantity != "mass":
            return np.full(len(values), np.nan)
        if quantity == "mass" and (self.relative or (scale == "relative" and self.unit == ERROR_UNIT)):
            return percent_of_truth(values, table["mass_true_kg"].to_numpy(dtype=float))
        return values


def _metrics(*entries: Metric) -> dict[str, Metric]:
    return {m.name: m for m in entries}


#: Every metric, in the vocabulary's order (README "Metrics").
METRICS = _metrics(
    Metric("rmse", "RMSE", "√(Σ e² / n)", term=errors.square, finish=np.sqrt),
    Metric("rmse_pct", "RMSE in % of the true mass", "100 · rmse / m (mass only; m = the truck's true mass)",
           unit="%", source="rmse", relative=True),
    Metric("bias", "bias (estimate − truth)", "Σ e / n", signed=True,
           term=errors.identity, finish=errors.identity),
    Metric("abs_bias", "|bias|", "|bias|", source="bias", transform=np.abs),
    Metric("p95_abs_error", "95th percentile of |error|", "P95 of |e| (linear interpolation)",
           reduce=errors.p95_abs),
    Metric("median_truck_p95", "median over trucks of the 95th percentile of |error|",
           "median over the trucks in the group of each truck's p95_abs_error there", source="p95_abs_error",
           across_trucks="median"),
    Metric("max_abs_error", "largest |error|", "max |e|", reduce=errors.max_abs),
    Metric("final_error", "error at the last sample", "e at the last scored sample", signed=True,
           reduce=errors.last),
    Metric("abs_final_error", "|error| at the last sample", "|final_error|", source="final_error", transform=np.abs),
    Metric("n_samples", "scored samples", "n, the scored samples with a finite error", unit="samples",
           reduce=errors.count),
    Metric("n_trucks", "trucks scored", "distinct trucks among the group's samples", unit="trucks"),
    Metric("converged", "share of trucks converged",
           "|e| / m ≤ converged_tolerance at every sample of the truck's last converged_window_s (mass only; "
           "0/1 per truck, a share over trucks)", unit="share", over_time=errors.converged),
    Metric("t_conv_5pct_s", "time to settle within ±5 %",
           "time from the first sample (warm-up included) until |e| / m ≤ 0.05 for good (mass only; NaN: never)",
           unit="s", over_time=errors.settled(0.05)),
    Metric("t_conv_2pct_s", "time to settle within ±2 %", "as t_conv_5pct_s within ±2 %", unit="s",
           over_time=errors.settled(0.02)),
    Metric("gated_share", "share of steps gated",
           "share of the truck's recorded steps (warm-up included) on which a present measurement was rejected "
           "(supervision or χ² gate)", unit="share", flag="gated",
           term=errors.identity, finish=errors.identity),
    Metric("updated_share", "share of steps updated",
           "share of the truck's recorded steps (warm-up included) with a measurement update", unit="share",
           flag="updated", term=errors.identity, finish=errors.identity),
)

#: Per command, in table order: the metrics it writes (and accepts as ``--metric`` where it has the option).
COMMAND_METRICS = {
    # summary.parquet: one row per truck, estimator and quantity
    "summary": ("rmse", "rmse_pct", "bias", "p95_abs_error", "max_abs_error", "final_error", "n_samples", "converged",
                "t_conv_5pct_s", "t_conv_2pct_s", "gated_share", "updated_share"),
    # fleet_scores.csv: means over trucks of the summary's per-truck metrics
    "scores": ("rmse", "rmse_pct", "bias", "p95_abs_error", "max_abs_error", "t_conv_5pct_s", "t_conv_2pct_s",
               "converged", "gated_share", "updated_share"),
    # condition_scores: per truck and driving condition (their fleet means are the per-condition rows of the scores)
    "conditions": ("rmse", "rmse_pct", "bias", "p95_abs_error"),
    "compare": ("rmse", "abs_bias", "p95_abs_error", "max_abs_error", "abs_final_error"),
    "map": ("rmse", "bias", "median_truck_p95", "n_samples", "n_trucks"),
    "estimate": ("rmse", "bias"),
}
#: The metrics of the pooled tables (conditions.csv, the maps): those that merge through sufficient statistics.
POOLED_METRICS = tuple(name for name, metric in METRICS.items() if metric.poolable)


def metrics_of(command: str) -> tuple[str, ...]:
    """The metric names ``command`` offers, in its table order (:data:`COMMAND_METRICS`)."""
    return COMMAND_METRICS[command]


def check_metric(name: str, command: str, source: object = None) -> Metric:
    """The metric ``name`` if ``command`` offers it.

    Raises
    ------
    ValueError
        One line: ``source`` (when given), the unknown name, the commands
        that do offer it (if any) and the metrics ``command`` has.
    """
    offered = metrics_of(command)
    if name in offered:
        return METRICS[name]
    elsewhere = f" (a metric of {', '.join(METRICS[name].commands)})" if name in METRICS else ""
    where = f"{source}: " if source is not None else ""
    raise ValueError(f"{where}unknown metric {name!r} for {command}{elsewhere}; available: {', '.join(offered)}")


def group_metrics(errors_table: pd.DataFrame | errors.ErrorColumns, by: list | Groups, names) -> pd.DataFrame:
    """The metrics ``names`` of every column of per-sample ``errors_table``, per group.

    Parameters
    ----------
    errors_table : DataFrame or ErrorColumns
        One column per (variant, quantity) (any column index), one row per
        sample; non-finite values count in no metric (:func:`analysis.metrics.errors.finite`).
        Its :class:`analysis.metrics.errors.ErrorColumns` sorts |e| once for several groupings.
    by : list or Groups
        Grouping keys (arrays or Series aligned with the rows), or their
        :class:`analysis.metrics.group_means.Groups` (numbered once for every metric).
    names : sequence of str
        Metrics computed from per-sample errors (:attr:`Metric.of_errors`).

    Returns
    -------
    DataFrame
        One row per observed group (sorted); columns (metric, *column of ``errors_table``).
    """
    sample = errors_table if isinstance(errors_table, errors.ErrorColumns) else errors.ErrorColumns(errors_table)
    groups = as_groups(by)
    return pd.concat({name: METRICS[name].per_group(sample, groups) for name in names}, axis=1)


def sample_value(name: str, errors_1d: np.ndarray) -> float:
    """The metric ``name`` of one group of per-sample errors (NaN when none is finite): :func:`group_metrics`
    with a single group."""
    values = np.asarray(errors_1d, dtype=float)
    table = group_metrics(pd.DataFrame({"e": values}), [np.zeros(values.size, dtype=np.int64)], [name])
    return float(table.iloc[0, 0]) if len(table) else np.nan


def pooled_rmse(n: np.ndarray, rmse: np.ndarray) -> float:
    """The RMSE of the union of groups from their counts nᵢ and RMSEs: √(Σ nᵢ·rmseᵢ² / Σ nᵢ).

    NaN when Σ nᵢ = 0.
    """
    metric = METRICS["rmse"]
    return float(metric.finish_sums(np.sum(n * metric.term(rmse)), n.sum())) if n.sum() else np.nan
