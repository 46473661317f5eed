"""Variants against each other over trucks: per-variant tables with CIs and ranks, paired tests, Holm.

Trucks are the independent units (samples of one truck are strongly
correlated).  For each quantity and per-truck metric (the compare command's
metrics of :mod:`analysis.metrics.registry`, on its relative scale) the
variants are ranked over the trucks scored for all of them and paired
against a reference, by default the rank-1 variant
(:mod:`analysis.compare.ranking`, tests in :mod:`analysis.compare.paired`).

Several run directories pool their trucks (a truck is keyed by run and truck
id); a batch directory (a pooled ``summary.parquet`` and no
``experiment.json``) stands for all its runs.  A replay directory
(``massgrade replay``) holds new variants on the trucks of its source run, so
its trucks are keyed by the source run's id: ``compare RUN_DIR REPLAY_DIR``
pairs the replayed variants with the recorded ones truck by truck.  The same
(run, estimator) from two directories is refused: a run given twice, or a
replay that kept a recorded variant's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from analysis.compare.markdown import add_comparison, figure_name
from analysis.compare.paired import PairedComparison
from analysis.compare.ranking import METRIC_UNITS, paired_against, rank_variants, require, truck_values, variants_of
from analysis.metrics.registry import METRICS, check_metric
from analysis.report.document import Document
from analysis.rundir import EXPERIMENT_FILE, UNIT_COLUMNS, load_summary, read_experiment
from sumo_net.files import write_csv_atomic, write_text_atomic

#: Columns of the comparison table (``comparison.csv``), in order.
TABLE_COLUMNS = [
    "quantity", "metric", "unit", "estimator", "reference", "n_trucks", "mean", "ci_low", "ci_high", "median",
    "rank", "mean_rank", "diff_mean", "diff_ci_low", "diff_ci_high", "n_better", "n_worse", "share_better",
    "sign_test_p", "wilcoxon_p", "sign_test_p_holm", "wilcoxon_p_holm",
]


# --------------------------------------------------------------------------- reading summaries


def read_summary(directory: str | Path) -> pd.DataFrame:
    """The scored trucks of a run directory, or of every run of a batch directory (its pooled summary).

    A replay directory's rows carry the run id of the run it replayed (its
    ``experiment.json`` ``replay.run_id``): they are the same trucks.

    Raises
    ------
    FileNotFoundError
        No ``summary.parquet`` in ``directory`` (not a finished run or batch).
    """
    summary = load_summary(directory)
    is_run = (Path(directory) / EXPERIMENT_FILE).is_file()  # a batch directory has none
    replayed = read_experiment(directory).get("replay") if is_run else None
    return summary.assign(run_id=replayed["run_id"]) if replayed else summary


def pooled_summary(run_dirs: list[str | Path]) -> pd.DataFrame:
    """The summaries of several run, batch or replay directories, one after the other.

    Raises
    ------
    ValueError
        The same (run id, estimator) from two directories: a run given twice
        (also inside a batch), or a replay variant named like a recorded one —
        its trucks would be counted twice.
    FileNotFoundError
        A directory without results.
    """
    summaries = [read_summary(d) for d in run_dirs]
    seen: dict[tuple[str, str], str] = {}
    repeated = []
    for summary, directory in zip(summaries, run_dirs):
        keys = dict.fromkeys(zip(summary["run_id"], summary["estimator"]))
        repeated += [f"{estimator} of run {run_id} ({seen[run_id, estimator]} and {directory})"
                     for run_id, estimator in keys if (run_id, estimator) in seen]
        seen.update({key: str(directory) for key in keys})
    if repeated:
        raise ValueError(f"given more than once: {'; '.join(repeated)} — a run given twice, or a replay "
                         f"variant that kept a recorded variant's name (rename it in the estimators file)")
    return pd.concat(summaries, ignore_index=True)


# --------------------------------------------------------------------------- many variants


@dataclass(frozen=True)
class VariantComparison:
    """What ``massgrade compare`` reports.

    Attributes
    ----------
    table : DataFrame
        Long format, :data:`TABLE_COLUMNS`: one row per (quantity, metric,
        estimator), estimators in rank order.
    values : dict
        {(quantity, metric): trucks × variants frame of :func:`truck_values`,
        columns in rank order}.
    dropped : dict
        {quantity: trucks left out because a variant has no value there}.
    n_runs : int
        Runs pooled (distinct run ids).
    confidence : float
    """

    table: pd.DataFrame
    values: dict[tuple[str, str], pd.DataFrame]
    dropped: dict[str, int]
    n_runs: int
    confidence: float

    def rows(self, quantity: str, metric: str) -> pd.DataFrame:
        """The table's rows of one (quantity, metric), indexed by estimator."""
        mask = (self.table["quantity"] == quantity) & (self.table["metric"] == metric)
        return self.table[mask].set_index("estimator")


def _quantities(summary: pd.DataFrame, quantities: list[str] | None, estimators: list[str] | None) -> list[str]:
    recorded = [q for q in METRIC_UNITS if variants_of(summary, q)]
    if quantities is not None:
        for q in quantities:
            require("quantity", q, recorded)
        return list(dict.fromkeys(quantities))
    if estimators is None:
        return recorded
    shared = [q for q in recorded if set(estimators) <= set(variants_of(summary, q))]
    if not shared:
        listing = "; ".join(f"{q}: {', '.join(variants_of(summary, q))}" for q in recorded)
        raise ValueError(f"estimators {', '.join(estimators)} share no quantity; estimators per quantity: {listing}")
    return shared


def compare_variants(summary: pd.DataFrame, quantities: list[str] | None = None, metrics: tuple[str, ...] = ("rmse",),
                     estimators: list[str] | None = None, reference: str | None = None,
                     n_resamples: int = 10_000, confidence: float = 0.95, seed: int = 0) -> VariantComparison:
    """Rank the variants of each quantity and pair them against a reference, per metric.

    Parameters
    ----------
    summary : DataFrame
        Summary rows of one or more runs (:func:`pooled_summary`).
    quantities : list of str, optional
        Default: every quantity every requested estimator has (all recorded
        quantities without ``estimators``).
    metrics : tuple of str
        Metrics the compare command offers (:data:`analysis.metrics.registry.COMMAND_METRICS`).
    estimators : list of str, optional
        Default: every variant of each quantity.
    reference : str, optional
        Variant the others are paired against, in the quantities that have
        it; elsewhere (and by default) the rank-1 variant of that metric.

    Raises
    ------
    ValueError
        Unknown quantity, metric, estimator or reference (listing what is
        available), or no truck scored for every variant.
    """
    chosen = _quantities(summary, quantities, estimators)
    for metric in metrics:
        check_metric(metric, "compare")
    if reference is not None:
        have = sorted({v for q in chosen for v in variants_of(summary, q)})
        require("reference", reference, have, f" for {', '.join(chosen)}")
    parts, values, dropped = [], {}, {}
    for quantity in chosen:
        for metric in metrics:
            per_truck = truck_values(summary, quantity, metric, estimators)
            units = [c for c in UNIT_COLUMNS if c in summary.columns]
            scored = summary.loc[summary["quantity"] == quantity, units].drop_duplicates()
            dropped[quantity] = len(scored) - len(per_truck)
            if per_truck.empty:
                raise ValueError(f"no truck has a finite {quantity} {metric} for every variant "
                                 f"({', '.join(per_truck.columns)})")
            ranked = rank_variants(per_truck, n_resamples, confidence, seed)
            ref = reference if reference in per_truck.columns else ranked.index[0]
            paired = paired_against(per_truck, ref, n_resamples, confidence, seed)
            part = ranked.join(paired).reset_index()
            part = part.assign(quantity=quantity, metric=metric, unit=METRIC_UNITS[quantity], reference=ref)
            parts.append(part[TABLE_COLUMNS])
            values[(quantity, metric)] = per_truck[list(ranked.index)]
    n_runs = summary["run_id"].nunique()
    return VariantComparison(pd.concat(parts, ignore_index=True), values, dropped, n_runs, confidence)


def paired_rmse(summary: pd.DataFrame, a: str, b: str, quantity: str) -> pd.DataFrame:
    """Per-truck RMSE of A and B (:func:`truck_values` with ``metric="rmse"``) as columns rmse_a, rmse_b.

    Returns
    -------
    DataFrame
        Columns run_id, truck_id, trip, rmse_a, rmse_b: the trips scored for both, sorted by run, truck and trip.
    """
    pairs = truck_values(summary, quantity, "rmse", [a, b]).rename(columns={a: "rmse_a", b: "rmse_b"})
    return pairs.reset_index()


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
    return Comparison(a, b, quantity, METRIC_UNITS[quantity], len(run_dirs), pairs, fitted)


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
        f"  Wilcoxon signed-rank p = {r.wilcoxon_p_:.3g}",
    ])


# --------------------------------------------------------------------------- tables and files


def write_comparison(result: VariantComparison, out_dir: str | Path) -> list[Path]:
    """Write ``comparison.csv`` (:data:`TABLE_COLUMNS`), ``comparison.md`` and one figure per (quantity, metric).

    Returns
    -------
    list of Path
        The CSV, the Markdown, then the PNGs (:func:`figure_name`), all in ``out_dir``, written atomically.
    """
    from analysis.compare.distributions import plot_comparison

    out_dir = Path(out_dir)
    figures = [plot_comparison(values, result.rows(quantity, metric), METRICS[metric].label,
                               METRIC_UNITS[quantity], quantity, out_dir / figure_name(quantity, metric),
                               result.confidence)
               for (quantity, metric), values in result.values.items()]
    doc = add_comparison(Document("Variant comparison"), result)
    csv = write_csv_atomic(result.table, out_dir / "comparison.csv")
    md = write_text_atomic(out_dir / "comparison.md", doc.markdown())
    return [csv, md, *figures]


def run_compare(run_dirs: list[str | Path], quantities: list[str] | None = None, metrics: tuple[str, ...] = ("rmse",),
                estimators: list[str] | None = None, reference: str | None = None, out_dir: str | Path | None = None,
                seed: int = 0) -> tuple[VariantComparison, list[Path]]:
    """What ``massgrade compare`` does: pool the runs, :func:`compare_variants`, :func:`write_comparison`.

    ``out_dir`` defaults to the first run directory.  A ValueError of
    :func:`compare_variants` (unknown estimator, metric, ...) is raised again
    with the run directories in front.
    """
    summary = pooled_summary(run_dirs)
    try:
        result = compare_variants(summary, quantities, metrics, estimators, reference, seed=seed)
    except ValueError as error:
        raise ValueError(f"{', '.join(map(str, run_dirs))}: {error}") from error
    return result, write_comparison(result, out_dir if out_dir is not None else run_dirs[0])
