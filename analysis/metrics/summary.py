"""Score a run: one row per (truck, trip, estimator, quantity), fleet means with bootstrap CIs, a fleet table.

The unit of every score is one trip of a truck (``trip`` 0 for its first; a
run with one trip per truck has one row per truck).  For each trip the
error of an estimate is e_k = x̂_k − x_k at its recorded steps after a
warm-up of ``warmup_s`` seconds on the road (the estimators' initial
transient).  Per trip, the metrics ``summary`` of
:data:`analysis.metrics.registry.COMMAND_METRICS`, each defined once in
:data:`analysis.metrics.registry.METRICS`:

* from the scored errors: ``rmse``, ``bias``, ``p95_abs_error``,
  ``max_abs_error``, ``final_error``, ``n_samples``; mass only ``rmse_pct``;
* mass only, from the relative error over time: ``converged`` (over the
  scored samples) and the settling times ``t_conv_5pct_s``,
  ``t_conv_2pct_s`` (over **all** recorded samples, the warm-up included);
* ``gated_share`` and ``updated_share`` — share of the truck's recorded steps
  (the warm-up included) on which the variant's ``<v>.gated`` or
  ``<v>.updated`` flag is set; a step with no usable measurement is neither,
  so the two add up to at most 1 (NaN when the run did not record the flag).

Units: mass in kg, slope in degrees (``unit`` says which; the absolute scale of the registry).

Fleet aggregates (:func:`fleet_means`) take trips as the independent units:
the mean over them of a per-trip metric with a percentile bootstrap 95 %
interval (:func:`analysis.metrics.bootstrap.bootstrap_ci`).  The fleet table
(:func:`fleet_table`, printed by ``massgrade run`` and ``massgrade summary``)
shows those means with their intervals, beside the mass RMSE in kg pooled
over all scored samples of all trucks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.metrics.bootstrap import bootstrap_ci
from analysis.metrics.group_means import Groups
from analysis.metrics.registry import ERROR_UNITS, METRICS, group_metrics, metrics_of, pooled_rmse
from analysis.report.document import format_number
from analysis.rundir import (
    StepChunks, estimate_column, parse_column, read_experiment, read_run_record, read_trucks, true_column,
)

#: Estimate column suffix, truth column and unit conversion per quantity.
QUANTITIES = {
    "mass": ("mass_kg", true_column("mass_kg"), 1.0, ERROR_UNITS["absolute"]["mass"]),
    "slope": ("slope_rad", true_column("slope_rad"), float(np.degrees(1.0)), ERROR_UNITS["absolute"]["slope"]),
}
#: The summary's metrics by how they are computed: from the scored errors, from the mass error over time
#: (mass rows only), from a per-step flag.
ERROR_METRICS = tuple(n for n in metrics_of("summary") if METRICS[n].of_errors)
TIME_METRICS = tuple(n for n in metrics_of("summary") if METRICS[n].over_time)
FLAG_METRICS = tuple(n for n in metrics_of("summary") if METRICS[n].flag)
#: Bootstrap resamples B of the fleet intervals.
N_RESAMPLES = 2000


def estimate_columns(columns: list[str]) -> dict[str, list[str]]:
    """{estimator variant: [quantity, ...]} found among recorded column names."""
    found: dict[str, list[str]] = {}
    for parsed in map(parse_column, columns):
        if parsed.kind != "estimate":
            continue
        for quantity, (suffix, *_rest) in QUANTITIES.items():
            if parsed.name == suffix:
                found.setdefault(parsed.variant, []).append(quantity)
    return found


def estimate_errors(steps: pd.DataFrame, variant: str, quantity: str) -> np.ndarray:
    """Per-sample error e_k = (x̂_k − x_k)·s of ``variant`` in the quantity's unit (s = 1 for kg, 180/π for deg)."""
    suffix, truth, scale, _unit = QUANTITIES[quantity]
    estimate = steps[estimate_column(variant, suffix)].to_numpy(dtype=float)
    return (estimate - steps[truth].to_numpy(dtype=float)) * scale


def _step_shares(steps: pd.DataFrame, variant: str, trucks: Groups, names: tuple[str, ...]) -> pd.DataFrame:
    """Per truck: the flag shares ``names`` of ``variant`` over all its recorded steps (NaN if not recorded)."""
    flags = {}
    for name in names:
        column = estimate_column(variant, METRICS[name].flag)
        flags[name] = steps[column].to_numpy(dtype=float) if column in steps.columns else np.full(len(steps), np.nan)
    flags = pd.DataFrame(flags)
    return pd.concat([METRICS[name].per_group(flags[[name]], trucks) for name in names], axis=1)


def _per_truck(steps: pd.DataFrame, variant: str, quantity: str, scored: np.ndarray, trucks: Groups,
               names: tuple[str, ...]) -> pd.DataFrame:
    """Per truck: the error metrics ``names`` of its scored samples (``trucks``: the scored rows' groups; a NaN
    estimate counts in no metric; a truck without a finite scored error has no row)."""
    errors = pd.DataFrame({"e": estimate_errors(steps, variant, quantity)[scored]})
    table = group_metrics(errors, trucks, names).droplevel(1, axis=1)
    return table[table["n_samples"].to_numpy() > 0]


def _truck_rows(steps: pd.DataFrame, variants: dict[str, list[str]], kinds: dict[str, str], scoring: dict,
                metrics: tuple[str, ...] = metrics_of("summary")) -> list[pd.DataFrame]:
    """The per-truck ``metrics`` (and the columns they derive from, and ``n_samples``) of whole trucks' recorded
    ``steps``: one table per (variant, quantity).

    The rows are numbered by truck once (:class:`analysis.metrics.group_means.Groups`) for every variant's metrics.
    """
    needed = {METRICS[name].source or name for name in metrics} | set(metrics) | {"n_samples"}
    error_metrics, time_metrics, flag_metrics = (tuple(n for n in group if n in needed)
                                                 for group in (ERROR_METRICS, TIME_METRICS, FLAG_METRICS))
    t_s = steps["t_s"].to_numpy(dtype=float)
    trucks = Groups([steps["truck_id"]])
    start = -trucks.maxima(-t_s).to_numpy()[:, 0]
    scored = t_s - start[np.maximum(trucks.ids, 0)] >= scoring["warmup_s"]
    scored_trucks = Groups([steps["truck_id"][scored].rename("truck_id")])
    rows = []
    for variant, quantities in variants.items():
        shares = _step_shares(steps, variant, trucks, flag_metrics) if flag_metrics else None
        for quantity in quantities:
            table = _per_truck(steps, variant, quantity, scored, scored_trucks, error_metrics)
            if quantity == "mass":
                rel = estimate_errors(steps, variant, quantity) / steps[true_column("mass_kg")].to_numpy()
                for name in time_metrics:  # the scored trucks only
                    table[name] = METRICS[name].over_time(t_s, trucks, rel, scored, scoring).reindex(table.index)
            table = (table if shares is None else table.join(shares)).assign(
                estimator=variant, kind=kinds.get(variant, variant), quantity=quantity, unit=QUANTITIES[quantity][3])
            rows.append(table.reset_index())
    return rows


def _add_trip_info(table: pd.DataFrame, trucks: pd.DataFrame) -> None:
    """In place: the trip's truck-table columns (``truck_id`` is its vehicle id until then), rmse_pct, converged."""
    info = trucks.loc[table["truck_id"].astype(str)]
    for column in ("truck_id", "trip", "truck_class", "route", "load_kg", "mass_true_kg"):
        table[column] = info[column].to_numpy()
    is_mass = table["quantity"] == "mass"
    table["rmse_pct"] = np.where(is_mass, METRICS["rmse_pct"].of_trucks(table, "mass"), np.nan)
    table["converged"] = table["converged"].astype("boolean").where(is_mass)


def score_steps(steps: pd.DataFrame, variants: dict[str, list[str]], kinds: dict[str, str], scoring: dict,
                trucks: pd.DataFrame, metrics: tuple[str, ...] | None = None) -> pd.DataFrame:
    """The summary's per-trip metrics of whole trips' steps held in memory, as :func:`summarize_run` scores them.

    Parameters
    ----------
    steps : DataFrame
        ``t_s``, ``truck_id`` (the trip's vehicle id, as :func:`analysis.rundir.read_steps` names it),
        ``true.mass_kg``, ``true.slope_rad`` and the estimate columns of ``variants`` (flags optional).
    variants : dict
        {variant: [quantity, ...]}.
    kinds : dict
        {variant: kind}.
    scoring : dict
        The run's ``[scoring]``.
    trucks : DataFrame
        The run's truck table indexed by ``vehicle_id``.
    metrics : tuple of str, optional
        The summary metrics to compute (default all; ``n_samples`` always, as it decides which trucks have a
        row); the others are NaN.

    Returns
    -------
    DataFrame
        One row per (trip, variant, quantity): ``truck_id``, ``trip``, ``truck_class``, ``route``, ``load_kg``,
        ``mass_true_kg``, ``estimator``, ``kind``, ``quantity``, ``unit`` and the summary's metrics.
    """
    table = pd.concat(_truck_rows(steps, variants, kinds, scoring, metrics or metrics_of("summary")),
                      ignore_index=True)
    table = table.reindex(columns=[*table.columns, *(c for c in metrics_of("summary") if c not in table.columns)])
    _add_trip_info(table, trucks)
    return table


def summarize_run(run_dir: Path, max_rows: int | None = None) -> pd.DataFrame:
    """The summary table of a run directory (see module docstring for the columns).

    The steps are read one truck group at a time (:meth:`analysis.rundir.StepChunks.groups`
    with ``max_rows``, default :data:`analysis.rundir.MAX_ROWS_PER_GROUP`), each group only the row groups
    that hold its trucks; every
    metric is per truck, so the table is the same for any grouping.
    """
    run_dir = Path(run_dir)
    meta = read_experiment(run_dir)
    trucks = read_trucks(run_dir).set_index("vehicle_id")  # the trips, by the id read_steps gives their rows
    trouble = read_run_record(run_dir).get("trouble_by_truck", {})
    chunks = StepChunks(run_dir)
    recorded = chunks.columns
    variants = estimate_columns(recorded)
    kinds = {v["name"]: v["kind"] for v in meta["estimators"]}
    needed = ["t_s", "truck_id", true_column("mass_kg"), true_column("slope_rad")]
    needed += [estimate_column(v, QUANTITIES[q][0]) for v, qs in variants.items() for q in qs]
    flags = [estimate_column(v, METRICS[name].flag) for v in variants for name in FLAG_METRICS]
    needed += [column for column in flags if column in recorded]
    rows = []
    for group in chunks.groups(max_rows):
        rows += _truck_rows(chunks.read(needed, group), variants, kinds, meta["scoring"])
    columns = [
        "run_id", "truck_id", "trip", "truck_class", "route", "load_kg", "mass_true_kg", "estimator", "kind",
        "quantity", *metrics_of("summary"), "unit", "sumo_teleports", "sumo_emergency_stops", "sumo_collisions",
        "removed_early",
    ]
    if not rows:
        return pd.DataFrame(columns=columns)
    summary = pd.concat(rows, ignore_index=True).reindex(columns=columns)
    trip = summary["truck_id"].astype(str)
    summary["run_id"] = meta["run_id"]
    _add_trip_info(summary, trucks)
    for column, key in (("sumo_teleports", "teleports"), ("sumo_emergency_stops", "emergency_stops"),
                        ("sumo_collisions", "collisions")):
        summary[column] = trip.map(trouble.get(key, {})).fillna(0).astype(np.int64).to_numpy()
    removed = set(trouble.get("removed_early", []))
    summary["removed_early"] = trip.isin(removed).to_numpy()
    summary = summary[columns].sort_values(["estimator", "quantity", "truck_id", "trip"], kind="stable")
    return summary.reset_index(drop=True)


def fleet_means(
    table: pd.DataFrame, by: list[str], metrics: list[str] | tuple[str, ...],
    n_resamples: int = N_RESAMPLES, confidence: float = 0.95, seed: int = 0,
) -> pd.DataFrame:
    """Mean over trucks of per-truck metrics, with percentile bootstrap intervals, per group.

    For a group and a metric with finite per-truck values x_1 … x_n (NaN
    values — a truck that never settled, a slope row's mass metric — are left
    out; booleans count as 0/1)

        x̄ = Σ x_i / n,   [ci_low, ci_high] = :func:`analysis.metrics.bootstrap.bootstrap_ci` (x, B, 1 − α, seed).

    Parameters
    ----------
    table : DataFrame
        One row per truck and group (e.g. :func:`summarize_run`, several runs allowed).
    by : list of str
        Grouping columns (e.g. ``["estimator", "quantity"]``).
    metrics : sequence of str
        Per-truck metric columns.
    n_resamples, confidence, seed
        Bootstrap resamples B, confidence 1 − α and seed (same seed, same intervals).

    Returns
    -------
    DataFrame
        One row per group, in order of first appearance: the ``by`` columns,
        ``n_trucks`` (rows of the group) and per metric m: ``m`` (x̄),
        ``m_ci_low``, ``m_ci_high`` and ``m_n`` (n, the trucks with a finite value).
    """
    rows = []
    for key, group in table.groupby(by, sort=False, observed=True):
        row = dict(zip(by, key if isinstance(key, tuple) else (key,)), n_trucks=len(group))
        for metric in metrics:
            x = group[metric].astype("Float64").to_numpy(dtype=float, na_value=np.nan)
            x = x[np.isfinite(x)]
            low, high = bootstrap_ci(x, n_resamples, confidence, seed) if x.size else (np.nan, np.nan)
            row.update({metric: x.mean() if x.size else np.nan, f"{metric}_ci_low": low, f"{metric}_ci_high": high,
                        f"{metric}_n": x.size})
        rows.append(row)
    columns = [*by, "n_trucks"] + [f"{m}{tail}" for m in metrics for tail in ("", "_ci_low", "_ci_high", "_n")]
    return pd.DataFrame(rows, columns=columns)


#: Fleet-table columns that are a mean over trucks with a CI: column -> (quantity, per-truck metric).
FLEET_TABLE_MEANS = {
    "mass_rmse_pct": ("mass", "rmse_pct"),
    "t_conv_5pct_s": ("mass", "t_conv_5pct_s"),
    "slope_rmse_deg": ("slope", "rmse"),
}


def fleet_table(summary: pd.DataFrame, n_resamples: int = N_RESAMPLES, seed: int = 0) -> pd.DataFrame:
    """Per estimator: the fleet table ``massgrade run`` prints.

    Columns: ``kind``, ``trucks``; ``mass_rmse_kg`` pooled over samples,
    √(Σ nᵢ·rmseᵢ² / Σ nᵢ) over the trucks i; means over trucks
    (:func:`fleet_means`) with ``_ci_low`` / ``_ci_high`` of
    :data:`FLEET_TABLE_MEANS` — ``mass_rmse_pct`` (rmse_pct), ``t_conv_5pct_s``
    (over the trucks that settled), ``slope_rmse_deg`` (per-truck slope
    RMSE); ``converged_5pct`` (share of trucks whose mass converged) and
    ``gated_share`` (mean over trucks; of the mass rows where the variant has
    both quantities, the share is the same).
    """
    missing = [c for c in metrics_of("scores") if c not in summary.columns]
    if missing:
        raise ValueError(f"the summary table lacks column(s) {', '.join(missing)}: written by an older massgrade; "
                         "summarize_run(run_dir) scores the run again")
    if summary.empty:
        return pd.DataFrame(columns=["kind", "trucks", "mass_rmse_kg", "converged_5pct", "gated_share"]
                            ).rename_axis("estimator")
    means = fleet_means(summary, ["estimator", "quantity"], ["rmse", "rmse_pct", "t_conv_5pct_s", "converged",
                                                             "gated_share"], n_resamples, seed=seed)
    means = means.set_index(["estimator", "quantity"])
    rows = {}
    for estimator, group in summary.groupby("estimator", sort=False):
        mass = group[group["quantity"] == "mass"]
        n = mass["n_samples"].to_numpy()
        row = {
            "kind": group["kind"].iloc[0],
            "trucks": len(group[["run_id", "truck_id"]].drop_duplicates()),
            "mass_rmse_kg": pooled_rmse(n, mass["rmse"].to_numpy()),
        }
        for column, (quantity, metric) in FLEET_TABLE_MEANS.items():
            found = (estimator, quantity) in means.index
            for tail in ("", "_ci_low", "_ci_high"):
                row[column + tail] = means.loc[(estimator, quantity), metric + tail] if found else np.nan
        has_mass = (estimator, "mass") in means.index
        row["converged_5pct"] = means.loc[(estimator, "mass"), "converged"] if has_mass else np.nan
        row["gated_share"] = means.loc[(estimator, "mass" if has_mass else "slope"), "gated_share"]
        rows[estimator] = row
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("estimator")


def format_interval(mean: float, low: float, high: float) -> str:
    """A mean with its interval, three significant digits: ``0.433 [0.412, 0.461]`` ("—" when not finite)."""
    return format_number(mean) if not np.isfinite(mean) else (
        f"{format_number(mean, 3)} [{format_number(low, 3)}, {format_number(high, 3)}]")


def format_fleet_table(table: pd.DataFrame, tolerance: float = 0.05) -> str:
    """The fleet table as text, as ``massgrade run`` prints it: each mean with its CI as ``0.433 [0.412, 0.461]``."""
    if table.empty:
        return "(no scored samples: every truck's record is shorter than the scoring warm-up)"
    shown = pd.DataFrame({"kind": table["kind"], "trucks": table["trucks"],
                          "mass_rmse_kg": table["mass_rmse_kg"].map(format_number)})
    for column in FLEET_TABLE_MEANS:
        mean, low, high = (table[column + tail].to_numpy(dtype=float) for tail in ("", "_ci_low", "_ci_high"))
        shown[column] = [format_interval(*cell) for cell in zip(mean, low, high)]
    shown[f"converged_{tolerance:.0%}"] = table["converged_5pct"].map(format_number)
    shown["gated"] = table["gated_share"].map(lambda x: format_number(x, 3))
    order = ["kind", "trucks", "mass_rmse_kg", "mass_rmse_pct", "t_conv_5pct_s", f"converged_{tolerance:.0%}",
             "slope_rmse_deg", "gated"]
    return "\n".join([
        "per-truck means over trucks [95 % bootstrap CI over trucks]; mass_rmse_kg pooled over all scored samples",
        shown[order].to_string(),
    ])
