"""The error budget's files: ``budget.csv``, ``budget.md`` and one PNG per quantity.

The table (one row per estimator, quantity and source; the reserved sources
``all`` and ``none``) is written as it is; the Markdown and the figures
sort each estimator's sources by their *contribution*
rmse_all − rmse_without, the error that switching the source off removes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.report.document import Document, format_number
from analysis.report.figures import save_figure
from sumo_net.files import write_csv_atomic, write_text_atomic

#: The budget's directory in a run directory (``massgrade budget``'s default ``--out``, ``[run] budget = true``).
BUDGET_DIR = "budget"
#: The budget's file names in its output directory; the figure is ``budget_<quantity>.png``.
BUDGET_CSV, BUDGET_MD = "budget.csv", "budget.md"
#: The reserved sources of the table.
RESERVED = ("all", "none")


def figure_name(quantity: str) -> str:
    """``budget_<quantity>.png``."""
    return f"budget_{quantity}.png"


def sources_by_contribution(rows: pd.DataFrame) -> pd.DataFrame:
    """One estimator's source rows (not the reserved ones) with ``contribution``, largest first."""
    sources = rows[~rows["source"].isin(RESERVED)].copy()
    sources["contribution"] = sources["rmse_all"] - sources["rmse_without"]
    return sources.sort_values("contribution", ascending=False, kind="stable")


def fleet_rows(table: pd.DataFrame, quantity: str) -> pd.DataFrame:
    """Per estimator of ``quantity``: all, none, floor, efficiency and its largest source, best (lowest all) first."""
    rows = []
    for estimator, group in table[table["quantity"] == quantity].groupby("estimator", sort=False):
        first = group.iloc[0]
        top = sources_by_contribution(group)
        none = group.loc[group["source"] == "none", "rmse_only"]
        rows.append({"estimator": estimator, "all": first["rmse_all"], "none": none.iloc[0] if len(none) else np.nan,
                     "floor": first["floor_rmse"], "efficiency": first["efficiency"],
                     "largest source": top["source"].iloc[0] if len(top) else "—",
                     "its contribution": top["contribution"].iloc[0] if len(top) else np.nan})
    return pd.DataFrame(rows).sort_values("all", kind="stable") if rows else pd.DataFrame(rows)


def _cells(frame: pd.DataFrame) -> pd.DataFrame:
    """Numbers as text (four significant digits)."""
    return frame.apply(lambda column: column.map(format_number) if column.dtype.kind == "f" else column.astype(str))


def budget_document(table: pd.DataFrame, run_label: str, figures: dict[str, str]) -> Document:
    """The ``budget.md`` document: per quantity the fleet rows, the figure and each estimator's sources."""
    doc = Document(f"Error budget of {run_label}")
    doc.paragraph("Fleet mean over trips of the per-trip RMSE after the warm-up (mass in % of the true mass, slope "
                  "in degrees). `all`: the run's own sensors and faults (equal to its summary); `none`: every "
                  "sensor error off and no faults, the model floor; `without`: this source off, every other as "
                  "recorded; `only`: this source on, every other off; contribution = all − without. `floor`: the "
                  "oracle batch estimate of the same sensors and gating over the whole trip; efficiency = "
                  "all / floor.")
    for quantity in ("mass", "slope"):
        fleet = fleet_rows(table, quantity)
        if fleet.empty:
            continue
        unit = table.loc[table["quantity"] == quantity, "unit"].iloc[0]
        doc.heading(f"{quantity} ({unit})")
        doc.table(_cells(fleet), align="l" + "r" * 4 + "lr")
        if quantity in figures:
            doc.image(figures[quantity], f"{quantity}: error with only each source on, sources by contribution")
        for estimator in fleet["estimator"]:
            rows = sources_by_contribution(table[(table["estimator"] == estimator) & (table["quantity"] == quantity)])
            doc.heading(estimator, level=3)
            doc.table(_cells(rows[["source", "contribution", "rmse_without", "rmse_only"]]), align="lrrr")
    return doc


def budget_figure(table: pd.DataFrame, quantity: str, columns: int = 3):
    """One panel per estimator: bars of rmse_only per source (by contribution), lines at none and all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fleet = fleet_rows(table, quantity)
    n = len(fleet)
    rows = int(np.ceil(n / columns))
    size = (max(4.2 * min(n, columns), 5.0), 2.8 * rows + 0.9)
    fig, axes = plt.subplots(rows, min(n, columns), figsize=size, squeeze=False)
    unit = table.loc[table["quantity"] == quantity, "unit"].iloc[0]
    for ax, (_, row) in zip(axes.flat, fleet.iterrows()):
        group = table[(table["estimator"] == row["estimator"]) & (table["quantity"] == quantity)]
        sources = sources_by_contribution(group)[::-1]
        ax.barh(sources["source"], sources["rmse_only"], color="tab:blue", label="only this source")
        ax.barh(sources["source"], sources["contribution"], left=0, color="tab:orange", alpha=0.6, height=0.4,
                label="contribution (all − without)")
        ax.axvline(row["none"], color="k", ls=":", label="none (model floor)")
        ax.axvline(row["all"], color="tab:red", ls="--", label="all")
        if np.isfinite(row["floor"]):
            ax.axvline(row["floor"], color="tab:green", ls="-.", label="batch floor")
        ax.set_title(row["estimator"], fontsize=9)
        ax.set_xlabel(f"RMSE, {unit}", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=3 if n > 1 else 2, frameon=False)
    fig.suptitle(f"{quantity} error budget: fleet mean of the per-trip RMSE", fontsize=10)
    fig.tight_layout(rect=(0, 0.9 / (2.8 * rows + 0.9), 1, 1))
    return fig


def write_budget(table: pd.DataFrame, out_dir: Path, run_label: str) -> list[Path]:
    """Write ``budget.csv``, a figure per quantity and ``budget.md`` into ``out_dir``; the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [write_csv_atomic(table, out_dir / BUDGET_CSV)]
    figures = {}
    for quantity in ("mass", "slope"):
        if (table["quantity"] == quantity).any():
            written.append(save_figure(budget_figure(table, quantity), out_dir / figure_name(quantity)))
            figures[quantity] = figure_name(quantity)
    written.append(write_text_atomic(out_dir / BUDGET_MD, budget_document(table, run_label, figures).markdown()))
    return written


def add_budget_section(doc: Document, run_dir: Path, out: Path) -> bool:
    """Add the error-budget section of ``RUN_DIR/budget/budget.csv`` to a run's report, if there is one.

    Per quantity: the fleet rows (:func:`fleet_rows`) and the figure, linked relative to ``out``.
    Returns whether it was added.
    """
    csv = Path(run_dir) / BUDGET_DIR / BUDGET_CSV
    if not csv.is_file():
        return False
    table = pd.read_csv(csv)
    doc.heading("Error budget")
    doc.paragraph(f"Each estimator's error by sensor error source (`massgrade budget`; every source in "
                  f"`{BUDGET_DIR}/{BUDGET_MD}`): `all` the run's own sensors, `none` every sensor error off and no "
                  "faults, the largest source by contribution (all − without), the oracle batch `floor` and "
                  "efficiency = all / floor.")
    for quantity in ("mass", "slope"):
        fleet = fleet_rows(table, quantity)
        if fleet.empty:
            continue
        doc.heading(quantity, level=3)
        doc.table(_cells(fleet), align="l" + "r" * 4 + "lr")
        figure = csv.parent / figure_name(quantity)
        if figure.is_file():
            doc.image(Path(os.path.relpath(figure, out)).as_posix(), f"{quantity} error budget")
    return True
