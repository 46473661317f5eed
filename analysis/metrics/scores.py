"""Scores of a run: per truck, per truck and driving condition, and fleet means with bootstrap CIs, as files.

:func:`score_run` computes, from the run directory alone (no SUMO):

* ``summary`` — one row per (truck, estimator, quantity), :func:`analysis.metrics.summary.summarize_run`;
* ``truck_conditions`` — one row per (truck, estimator, quantity, condition,
  label), :func:`analysis.metrics.conditions.condition_truck_scores`, with ``run_id``;
* ``fleet`` — fleet aggregates (:func:`fleet_scores`): per (estimator,
  quantity) over all scored samples (``condition`` = ``label`` = ``"all"``)
  and per condition label, the mean over trucks of every per-truck metric
  with its percentile bootstrap 95 % interval;
* ``conditions`` — the pooled condition table of ``massgrade conditions``
  (:func:`analysis.metrics.conditions.condition_accuracy`) with the fleet intervals
  of the per-truck RMSE (:func:`analysis.metrics.conditions.with_fleet_intervals`).

:func:`write_scores` writes them (atomically) as ``fleet_scores.csv``,
``condition_scores.parquet``, ``condition_scores.csv`` and ``conditions.csv``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.metrics.conditions import (
    CONDITION_METRICS, LABEL_COLUMNS, DrivingConditions, condition_sums, condition_truck_parts,
    merge_condition_truck_scores, pooled_condition_accuracy, with_fleet_intervals,
)
from analysis.rundir import chunk_paths
from analysis.metrics.registry import METRICS, check_metric, metrics_of
from analysis.metrics.samples import ScoredRun, scan_scored, scored_variants
from analysis.metrics.summary import N_RESAMPLES, fleet_means, format_interval, summarize_run
from sumo_net.files import write_atomically

#: The label of the fleet rows over all scored samples.
ALL = "all"
#: Every metric of the fleet table, in its column order: the summary's per-truck metrics the fleet means take.
SCORE_METRICS = metrics_of("scores")
#: File names written by :func:`write_scores`.
FILES = ("fleet_scores.csv", "condition_scores.parquet", "condition_scores.csv", "conditions.csv")


def fleet_scores(
    summary: pd.DataFrame, truck_conditions: pd.DataFrame, n_resamples: int = N_RESAMPLES, seed: int = 0,
    min_samples: int = 10,
) -> pd.DataFrame:
    """Fleet means with bootstrap CIs over trucks, overall and per condition label.

    Parameters
    ----------
    summary : DataFrame
        Per truck (:func:`analysis.metrics.summary.summarize_run`; several runs allowed).
    truck_conditions : DataFrame
        Per truck and label (:func:`analysis.metrics.conditions.condition_truck_scores`).
    n_resamples, seed
        Bootstrap resamples and seed (:func:`analysis.metrics.summary.fleet_means`).
    min_samples : int
        A truck enters the mean of a condition label only with at least this
        many scored samples in it (default 10, 1 s at 10 Hz), so a truck that
        brushed a label for a step does not weigh as much as one that drove it.

    Returns
    -------
    DataFrame
        One row per (estimator, quantity, condition, label): ``estimator``,
        ``kind``, ``quantity``, ``unit``, ``condition``, ``label`` (``"all"``
        for the rows over all samples, first), ``n_trucks`` and per metric m
        of :data:`SCORE_METRICS` ``m``, ``m_ci_low``, ``m_ci_high``, ``m_n``
        (the per-condition rows have :data:`analysis.metrics.conditions.CONDITION_METRICS`
        only; the others are NaN there).
    """
    keys = ["estimator", "kind", "quantity", "unit"]
    overall = fleet_means(summary, keys, SCORE_METRICS, n_resamples, seed=seed).assign(condition=ALL, label=ALL)
    kinds = summary.drop_duplicates("estimator").set_index("estimator")["kind"]
    enough = truck_conditions[truck_conditions["n_samples"] >= min_samples]
    per_label = fleet_means(enough.assign(kind=enough["estimator"].map(kinds)), [*keys, "condition", "label"],
                            CONDITION_METRICS, n_resamples, seed=seed)
    columns = [*keys, "condition", "label", "n_trucks"]
    columns += [f"{m}{tail}" for m in SCORE_METRICS for tail in ("", "_ci_low", "_ci_high", "_n")]
    fleet = pd.concat([overall, per_label], ignore_index=True).reindex(columns=columns)
    counts = [f"{m}_n" for m in SCORE_METRICS]
    fleet[counts] = fleet[counts].fillna(0).astype(np.int64)  # a metric a row does not have: no truck has it
    return fleet


@dataclass(frozen=True)
class RunScores:
    """The scores of one run (module docstring); ``variants`` = {estimator: [quantity, ...]} scored."""

    run_dir: Path
    variants: dict[str, list[str]]
    summary: pd.DataFrame
    truck_conditions: pd.DataFrame
    fleet: pd.DataFrame
    conditions: pd.DataFrame


class ConditionPass:
    """The per-group part of :func:`score_run`: per-truck condition scores and pooled sums of each truck group.

    A :class:`analysis.metrics.samples.ScoredReader` (:func:`analysis.metrics.samples.scan_scored`).

    Parameters
    ----------
    variants : dict
        {variant: [quantity, ...]} to score (:func:`analysis.metrics.samples.scored_variants`).
    conditions : DrivingConditions, optional
        The condition bins (default: :class:`analysis.metrics.conditions.DrivingConditions`).
    """

    columns = LABEL_COLUMNS

    def __init__(self, variants: dict[str, list[str]], conditions: DrivingConditions | None = None) -> None:
        self.variants = variants
        self.conditions = conditions
        self.truck_parts_: list[pd.DataFrame] = []
        self.sums_: list = []

    def add(self, piece: ScoredRun) -> None:
        """Score one truck group's samples."""
        self.truck_parts_.append(condition_truck_parts(piece.steps, self.variants, self.conditions))
        self.sums_.append(condition_sums(piece.steps, self.variants, self.conditions))

    def scores(self, run_dir: Path, summary: pd.DataFrame, n_resamples: int = N_RESAMPLES, seed: int = 0,
               min_samples: int = 10) -> RunScores:
        """The :class:`RunScores` of the groups added, with the run's ``summary`` (parameters of :func:`score_run`)."""
        summary = summary[summary["estimator"].isin(self.variants)].reset_index(drop=True)
        per_truck = merge_condition_truck_scores(self.truck_parts_)
        per_truck.insert(0, "run_id", summary["run_id"].iloc[0] if len(summary) else "")
        fleet = fleet_scores(summary, per_truck, n_resamples, seed, min_samples)
        table = with_fleet_intervals(pooled_condition_accuracy(self.sums_, self.variants, self.conditions),
                                     fleet[fleet["condition"] != ALL])
        return RunScores(run_dir, self.variants, summary, per_truck, fleet, table)


def score_run(
    run_dir: str | Path, estimators: list[str] | None = None, conditions: DrivingConditions | None = None,
    n_resamples: int = N_RESAMPLES, seed: int = 0, min_samples: int = 10, summary: pd.DataFrame | None = None,
    max_rows: int | None = None,
) -> RunScores:
    """Score a run directory (module docstring).

    The scored samples are read one truck group at a time
    (:func:`analysis.metrics.samples.scan_scored` of a :class:`ConditionPass`): the per-truck tables are the
    groups' tables put together, the pooled condition table merges the
    groups' sums (:func:`analysis.metrics.conditions.pooled_condition_accuracy`).

    Parameters
    ----------
    run_dir : path
    estimators : list of str, optional
        Variants to score (default: all of the run).
    conditions : DrivingConditions, optional
        The condition bins (default: :class:`analysis.metrics.conditions.DrivingConditions`).
    n_resamples, seed, min_samples
        See :func:`fleet_scores`.
    summary : DataFrame, optional
        The run's :func:`analysis.metrics.summary.summarize_run` table if at hand
        (e.g. its ``summary.parquet``); default: scored again.
    max_rows : int, optional
        Rows per truck group (default :data:`analysis.rundir.MAX_ROWS_PER_GROUP`).

    Raises
    ------
    FileNotFoundError
        Not a run directory (names the missing file), or no recorded steps.
    ValueError
        An unknown estimator (lists the run's estimators).
    """
    run_dir = Path(run_dir)
    if not chunk_paths(run_dir):
        raise FileNotFoundError(f"{run_dir}: no recorded steps (manifest.json lists no chunk of steps/)")
    pending = ConditionPass(scored_variants(run_dir, estimators), conditions)
    scan_scored(run_dir, [pending], estimators, max_rows)
    summary = summarize_run(run_dir, max_rows) if summary is None else summary
    return pending.scores(run_dir, summary, n_resamples, seed, min_samples)


def write_scores(
    run_dir: str | Path, out_dir: str | Path | None = None, estimators: list[str] | None = None,
    conditions: DrivingConditions | None = None, n_resamples: int = N_RESAMPLES, seed: int = 0,
    min_samples: int = 10,
) -> tuple[RunScores, list[Path]]:
    """:func:`score_run`, written as :data:`FILES` into ``out_dir`` (default: the run directory).

    Returns
    -------
    scores : RunScores
    paths : list of Path
        The files written, in :data:`FILES` order.
    """
    scores = score_run(run_dir, estimators, conditions, n_resamples, seed, min_samples)
    out = Path(out_dir) if out_dir is not None else Path(run_dir)
    writers = [
        lambda tmp: scores.fleet.to_csv(tmp, index=False),
        lambda tmp: scores.truck_conditions.to_parquet(tmp, index=False),
        lambda tmp: scores.truck_conditions.to_csv(tmp, index=False),
        lambda tmp: scores.conditions.to_csv(tmp, index=False),
    ]
    return scores, [write_atomically(out / name, write) for name, write in zip(FILES, writers)]


def metric_table(fleet: pd.DataFrame, metric: str, source: str | Path = "fleet scores") -> pd.DataFrame:
    """One metric of the fleet scores as text cells ``mean [ci_low, ci_high]``: rows (condition, label), columns
    variants.

    Columns are named ``<estimator>.<quantity> [<unit>]`` (the metric's unit,
    :meth:`analysis.metrics.registry.Metric.unit_for`); rows where no variant has a value are left out.

    Raises
    ------
    ValueError
        ``metric`` is not one of :data:`SCORE_METRICS` (the message lists them).
    """
    check_metric(metric, "scores", source)
    rows = fleet[np.isfinite(fleet[metric].to_numpy(dtype=float))]
    cells = [format_interval(*cell) for cell in zip(rows[metric], rows[f"{metric}_ci_low"], rows[f"{metric}_ci_high"])]
    names = rows["estimator"] + "." + rows["quantity"] + " [" + rows["quantity"].map(METRICS[metric].unit_for) + "]"
    wide = pd.DataFrame({"condition": rows["condition"], "label": rows["label"], "variant": names, "cell": cells})
    table = wide.pivot(index=["condition", "label"], columns="variant", values="cell")
    order = list(dict.fromkeys(zip(rows["condition"], rows["label"])))
    return table.reindex(index=pd.MultiIndex.from_tuples(order, names=["condition", "label"]),
                         columns=list(dict.fromkeys(names))).fillna("—")
