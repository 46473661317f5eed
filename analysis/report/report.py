"""The report of a run directory: ``report.md`` and ``report.html`` with its tables and figures.

This module only assembles; every number comes from the module that owns it:

* run facts — ``experiment.json``, ``run.json`` and ``trucks.parquet``;
* fleet table — :func:`analysis.metrics.summary.fleet_table` (per-truck means with
  bootstrap CIs over trucks, pooled mass RMSE);
* variant comparison — :func:`analysis.compare.compare.compare_variants` of the RMSE
  per quantity (ranks, paired tests, Holm), its figures
  (:mod:`analysis.compare.distributions`) and ``comparison.csv`` / ``.md``;
* estimates over time — :mod:`analysis.report.timeseries` for the median and the worst
  truck by the best slope variant's RMSE (by the best mass variant's if the
  run has no slope estimator), showing the :data:`SHOWN_VARIANTS` best
  variants of each quantity;
* driving conditions — :func:`analysis.metrics.scores.score_run` of the shown
  variants: per condition the mean over trucks of the per-truck RMSE with its CI;
* maps — :func:`analysis.maps.maps.write_maps` (network, elevation and along-route
  figures of the shown slope variants, in ``maps/``; the report shows the
  network figure with all of them, not its per-variant copies).

The conditions and the maps come from one pass over the steps
(:func:`analysis.metrics.samples.scan_scored` of a
:class:`analysis.metrics.scores.ConditionPass` and a :class:`analysis.maps.maps.MapPass`);
the time series read only the row groups of their two trucks.

Figures are linked by paths relative to the report, so the directory can be
copied.  A run without scored samples (every truck shorter than the warm-up)
gets a report with its facts that says so.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from analysis.compare.compare import VariantComparison, compare_variants, read_summary, write_comparison
from analysis.compare.markdown import add_comparison
from analysis.compare.ranking import METRIC_UNITS
from analysis.report.budget import add_budget_section
from analysis.report.document import Document, format_number
from analysis.rundir import SUMMARY_FILE, read_experiment, read_run_record, read_trucks
from analysis.metrics.conditions import truck_rmse_column
from analysis.metrics.registry import metrics_of
from analysis.metrics.summary import FLEET_TABLE_MEANS, fleet_table, format_interval
from sumo_net.files import write_text_atomic
from sumo_net.fleet import trip_vehicle_id

if TYPE_CHECKING:
    from analysis.maps.maps import MapPass
    from analysis.metrics.scores import RunScores

#: Variants of each quantity shown in the time series, condition table and maps: the best by mean RMSE.
SHOWN_VARIANTS = 3


def _counts(values: pd.Series) -> str:
    return ", ".join(f"{name} {count}" for name, count in values.value_counts(sort=False).sort_index().items())


def _truck_count(trucks: pd.DataFrame) -> str:
    """"48", or "12 (36 trips)" when the trucks drive several trips."""
    n = trucks["truck_id"].nunique()
    return str(n) if len(trucks) == n else f"{n} ({len(trucks)} trips)"


def run_facts(run_dir: Path) -> pd.DataFrame:
    """Two text columns (item, value): experiment, seed, fleet, duration, wall time, status and SUMO trouble."""
    meta = read_experiment(run_dir)
    run = read_run_record(run_dir)
    trucks = read_trucks(run_dir)
    trouble = run.get("sumo_trouble", {})
    facts = {
        "experiment": f"{meta['name']} ({meta.get('source', '?')})",
        "run id": meta["run_id"],
        "seed": str(meta["seed"]),
        "trucks": f"{_truck_count(trucks)} — by class: {_counts(trucks.loc[trucks['trip'] == 0, 'truck_class'])}; "
                  f"by route: {_counts(trucks.loc[trucks['trip'] == 0, 'route'])}",
        "simulated": f"{run.get('simulated_s', float('nan')):.1f} s at {meta['run']['step_s']:g} s steps "
                     f"({run.get('truck_steps', 0):,} truck-steps)",
        "wall time": f"{run.get('wall_s', float('nan')):.1f} s",
        "status": str(run.get("status", "?")) + (f" (by {run['interrupted_by']})" if run.get("interrupted_by") else ""),
        "SUMO trouble": ", ".join(f"{count} {name.replace('_', ' ')}" for name, count in trouble.items()) or "none",
        "estimator variants": str(len(meta["estimators"])),
        "faults": ", ".join(f["name"] for f in meta.get("faults", [])) or "none",
        "scoring": f"after a {meta['scoring']['warmup_s']:g} s warm-up per truck",
    }
    return pd.DataFrame({"item": list(facts), "value": list(facts.values())})


def fleet_cells(table: pd.DataFrame, tolerance: float = 0.05) -> pd.DataFrame:
    """The fleet table (:func:`analysis.metrics.summary.fleet_table`) as text: each mean over trucks with its CI.

    ``converged_5pct`` is shown as ``converged_<tolerance>`` (the run's ``converged_tolerance``), as
    :func:`analysis.metrics.summary.format_fleet_table` does.
    """
    cells = pd.DataFrame({"estimator": table.index, "kind": table["kind"].to_numpy(),
                          "trucks": table["trucks"].astype(str).to_numpy(),
                          "mass_rmse_kg": table["mass_rmse_kg"].map(format_number).to_numpy()})
    for column in FLEET_TABLE_MEANS:
        mean, low, high = (table[column + tail].to_numpy(dtype=float) for tail in ("", "_ci_low", "_ci_high"))
        cells[column] = [format_interval(m, a, b) for m, a, b in zip(mean, low, high)]
    cells[f"converged_{tolerance:.0%}"] = table["converged_5pct"].map(format_number).to_numpy()
    cells["gated_share"] = table["gated_share"].map(format_number).to_numpy()
    return cells


def condition_cells(table: pd.DataFrame, shown: dict[str, list[str]]) -> pd.DataFrame:
    """The condition table (:attr:`analysis.metrics.scores.RunScores.conditions`) as text: counts, per shown variant the
    mean over trucks of the per-truck RMSE in the condition with its CI.

    An IMM variant among the shown slope variants also gets its mean kinematic-mode probability.
    """
    cells = table[["condition", "bin", "n_samples", "n_trucks"]].astype(str)
    for quantity, names in shown.items():
        for name in names:
            column = truck_rmse_column(name, quantity)
            cells[f"{name} {quantity} RMSE [{METRIC_UNITS[quantity]}]"] = [
                format_interval(*cell) for cell in zip(table[column], table[column + "_ci_low"],
                                                       table[column + "_ci_high"])]
            if quantity == "slope" and f"{name}.p_kinematic_mean" in table:
                cells[f"{name} p(kinematic)"] = table[f"{name}.p_kinematic_mean"].map(lambda p: f"{p:.2f}")
    return cells


#: Caption of a map figure by the prefix of its file name (:func:`analysis.maps.maps.run_map`), ``{}`` = the rest.
MAP_CAPTIONS = {
    "network_": "network: {} per edge, over every truck that drove it",
    "elevation_": "{}: altitude integrated from the slope estimates, and slope per segment against the road",
    "along_": "{}: slope error along the route (each truck's mean per bin: median and 10–90 % band over trucks), "
              "designed slope and curvature",
}


def map_caption(stem: str) -> str:
    """The caption of a map figure from its file stem (the stem itself for an unknown kind)."""
    for prefix, caption in MAP_CAPTIONS.items():
        if stem.startswith(prefix):
            return caption.format(stem[len(prefix):].replace("_", " ") if prefix == "network_" else stem[len(prefix):])
    return stem


def _relative(paths: list[Path], root: Path) -> list[str]:
    return [Path(p).resolve().relative_to(root.resolve()).as_posix() for p in paths]


def write_report(run_dir: str | Path, out_dir: str | Path | None = None, seed: int = 0,
                 maps: bool = True) -> list[Path]:
    """Write ``report.md`` and ``report.html`` of a run, with every table and figure they link.

    Parameters
    ----------
    run_dir : path
        A finished run directory (with ``summary.parquet``).
    out_dir : path, optional
        Where the report and its figures go (default ``run_dir``).
    seed : int
        Bootstrap seed of the comparison.
    maps : bool
        Draw the maps (the slowest part: a few seconds per route).

    Returns
    -------
    list of Path
        report.md, report.html, then every other file written.

    Raises
    ------
    FileNotFoundError
        ``run_dir`` holds no results (names the missing file).
    ValueError
        Its ``summary.parquet`` lacks per-truck metrics the fleet scores take
        (:func:`analysis.metrics.registry.metrics_of` ``"scores"``).
    """
    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else run_dir
    summary = read_summary(run_dir)
    missing = [c for c in metrics_of("scores") if c not in summary.columns]
    if missing:
        raise ValueError(f"{run_dir / SUMMARY_FILE}: no column(s) {', '.join(missing)} (written by an older "
                         f"massgrade; run the experiment again to re-score it)")
    facts = run_facts(run_dir)
    doc = Document(f"massgrade report: {facts.loc[facts['item'] == 'run id', 'value'].iloc[0]}")
    doc.heading("Run").table(facts, align="ll")
    if summary.empty:
        doc.paragraph("**No scored samples**: every truck's record is shorter than the scoring warm-up, so there "
                      "are no errors to report.")
        return _write(doc, out)
    _add_fleet_table(doc, run_dir, summary, seed)
    comparison = compare_variants(summary, seed=seed)
    written = write_comparison(comparison, out)
    doc.heading("Variant comparison")
    doc.paragraph("Also in `comparison.csv` and `comparison.md` (`massgrade compare` gives the same).")
    add_comparison(doc, comparison, level=3)
    shown = {q: list(values.columns[:SHOWN_VARIANTS]) for (q, _m), values in comparison.values.items()}
    written += _add_timeseries(doc, run_dir, comparison, shown, out)
    scores, mapped = _scan_shown(run_dir, summary, shown, seed, maps)
    _add_conditions(doc, scores, shown)
    if mapped is not None:
        written += _add_maps(doc, mapped.write(out / "maps", per_estimator=False).pngs, shown["slope"], out)
    add_budget_section(doc, run_dir, out)
    return [*_write(doc, out), *written]


def _add_fleet_table(doc: Document, run_dir: Path, summary: pd.DataFrame, seed: int) -> None:
    """The report's fleet table section (:func:`fleet_cells`)."""
    scoring = read_experiment(run_dir)["scoring"]
    tolerance = scoring["converged_tolerance"]
    doc.heading("Fleet table")
    doc.paragraph("Per estimator: `mass_rmse_kg` pooled over all scored samples; the other columns are means over "
                  "trucks with a 95 % bootstrap CI over trucks (`t_conv_5pct_s`: time until the mass error "
                  f"settled within ±5 %, over the trucks where it did); `converged_{tolerance:.0%}` = share of trucks "
                  f"whose mass error stayed within {100 * tolerance:g} % over their last "
                  f"{scoring['converged_window_s']:g} s; "
                  "`gated_share` = share of the recorded steps on which the variant rejected a present "
                  "measurement (supervision or χ² gate).")
    cells = fleet_cells(fleet_table(summary, seed=seed), tolerance)
    doc.table(cells, align="ll" + "r" * (cells.shape[1] - 2))


def _add_timeseries(doc: Document, run_dir: Path, comparison: VariantComparison, shown: dict[str, list[str]],
                    out: Path) -> list[Path]:
    """The estimates-over-time section: the median and the worst truck by the best variant's RMSE; its PNGs."""
    from analysis.report.timeseries import representative_trucks, write_truck_figures

    by = "slope" if "slope" in shown else "mass"
    best = shown[by][0]
    per_trip = comparison.values[(by, "rmse")][best].droplevel("run_id")
    if per_trip.index.nlevels == 2:   # (truck_id, trip) -> the id read_steps gives the trip's rows
        per_trip.index = [trip_vehicle_id(str(truck), int(trip)) for truck, trip in per_trip.index]
    trucks = representative_trucks(per_trip)
    caption = f"{by} RMSE of {best}"
    figures = write_truck_figures(run_dir, trucks, shown, out, caption)
    doc.heading("Estimates over time")
    doc.paragraph(f"The median and the worst truck by the {caption}, with the {SHOWN_VARIANTS} best variants of each "
                  "quantity; red bands and ticks: a fault was active.")
    for (role, truck), path in zip(trucks.items(), _relative(figures, out)):
        doc.image(path, f"{truck} ({role} by {caption}): estimates against truth over time")
    return figures


def _scan_shown(run_dir: Path, summary: pd.DataFrame, shown: dict[str, list[str]], seed: int,
                maps: bool) -> tuple[RunScores, MapPass | None]:
    """The condition scores of the shown variants and, with ``maps``, the map pass of the shown slope variants
    (:func:`analysis.maps.maps.write_maps`'s), from one pass over the steps
    (:func:`analysis.metrics.samples.scan_scored`)."""
    from analysis.maps.maps import MapPass
    from analysis.metrics.samples import scan_scored, scored_variants
    from analysis.metrics.scores import ConditionPass

    names = list(dict.fromkeys(v for variants in shown.values() for v in variants))
    conditions = ConditionPass(scored_variants(run_dir, names))
    mapped = MapPass(run_dir, estimators=shown["slope"]) if maps and "slope" in shown else None
    scan_scored(run_dir, [conditions] if mapped is None else [conditions, mapped], names)
    return conditions.scores(run_dir, summary, seed=seed), mapped


def _add_conditions(doc: Document, scores: RunScores, shown: dict[str, list[str]]) -> None:
    """The driving-conditions section (:func:`condition_cells` of the shown variants)."""
    doc.heading("Driving conditions")
    doc.paragraph("Per condition: each truck's RMSE over its scored samples in it (trucks with at least 10), the mean "
                  "over trucks with a 95 % bootstrap CI over trucks; p(kinematic) = the IMM's mean kinematic-mode "
                  "probability. Every variant, pooled RMSEs and biases: `massgrade conditions`.")
    doc.table(condition_cells(scores.conditions, shown))


def _add_maps(doc: Document, pngs: list[Path], slope_variants: list[str], out: Path) -> list[Path]:
    """The maps section (the PNGs of :func:`analysis.maps.maps.write_maps` of the shown slope variants); the PNGs."""
    doc.heading("Maps")
    doc.paragraph(f"Slope accuracy along the roads for {', '.join(slope_variants)} (`massgrade map`; tables and "
                  "edgeData in `maps/`).")
    # the network PNG shows every shown variant on one colour scale; its per-variant copies stay in maps/ only
    combined = [p for p in pngs if not any(p.stem.endswith(f"_{name}") for name in slope_variants)]
    for path in _relative(combined, out):
        doc.image(path, map_caption(Path(path).stem))
    return pngs


def _write(doc: Document, out: Path) -> list[Path]:
    return [write_text_atomic(out / "report.md", doc.markdown()), write_text_atomic(out / "report.html", doc.html())]
