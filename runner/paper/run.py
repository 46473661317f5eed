"""``massgrade paper``: run the paper's cases, tabulate them, redraw its figures, write the report.

:func:`run_paper` runs the cases' experiments with :mod:`runner.execute.batch`
(so a stopped run resumes) and writes beside the batch's run directories:

* ``paper_tables.csv`` and ``paper_tables.md`` (:mod:`runner.paper.tables`);
* ``figures/fig<NN>_*.png`` -- the counterparts of the paper's figures
  (:data:`~runner.paper.cases.PAPER_FIGURES`, drawn by :mod:`runner.paper.figures`
  from the paper-like runs);
* ``paper_report.md`` -- :mod:`runner.paper.report`: each table against the
  paper, where and why they differ (from :mod:`runner.paper.diagnostics`),
  and the figures.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from runner.execute.batch import plan_batch, run_batch
from runner.paper.cases import (FIGURE_SENSORS, PAPER_CASES, PAPER_FIGURES, SENSOR_SETTINGS, PaperCase, PaperFigure,
                                experiment_name, experiment_paths)
from runner.paper.diagnostics import mass_diagnostics, slope_diagnostics
from runner.paper.figures import mass_figure, mode_figure, slope_figure, truck_with_load
from runner.paper.report import report_markdown
from runner.paper.tables import long_table, paper_tables, tables_markdown
from sumo_net.files import write_csv_atomic, write_text_atomic


def draw_figures(run_dirs: dict[str, Path], out_dir: Path,
                 figures: tuple[PaperFigure, ...] = PAPER_FIGURES) -> dict[str, Path]:
    """Draw the figures whose case has a :data:`FIGURE_SENSORS` run in ``run_dirs`` ({case: run dir}).

    Returns
    -------
    dict
        {figure file: written path}, in :data:`PAPER_FIGURES` order.
    """
    written = {}
    for figure in figures:
        if figure.case not in run_dirs:
            continue
        run_dir, path = run_dirs[figure.case], Path(out_dir) / figure.file
        truck_id = truck_with_load(run_dir, figure.load_kg)
        reference = f"Fig. {figure.number} on the bench" if figure.number is not None else "Bench figure"
        title = f"{reference}: case {figure.case}, {figure.load_kg:.0f} kg load, {FIGURE_SENSORS} sensors"
        variants = list(figure.panels[0][1])
        if figure.kind == "mass":
            written[figure.file] = mass_figure(run_dir, truck_id, variants, title, path)
        elif figure.kind == "modes":
            written[figure.file] = mode_figure(run_dir, truck_id, variants, title, path)
        else:
            panels = [(heading, list(names)) for heading, names in figure.panels]
            written[figure.file] = slope_figure(run_dir, truck_id, panels, title, path)
    return written


def case_diagnostics(case: PaperCase, run_dir: Path) -> pd.DataFrame:
    """:func:`runner.paper.diagnostics.mass_diagnostics` (mass) or ``slope_diagnostics`` of a case's run."""
    if case.quantity == "mass":
        return mass_diagnostics(run_dir, [e for e in case.estimators if e in ("ffrls", "mffrls")])
    return slope_diagnostics(run_dir, list(case.estimators))


def run_paper(out_dir: str | Path, workers: int = 2, cases: tuple[PaperCase, ...] = PAPER_CASES) -> pd.DataFrame:
    """Run the paper's experiments (runs already complete are kept) and write tables, figures and report.

    Parameters
    ----------
    out_dir : path
        Batch directory: one run directory per experiment, the pooled
        ``summary.parquet``, ``paper_tables.csv``, ``paper_tables.md``,
        ``figures/`` and ``paper_report.md`` (module docstring).
    workers : int
        Worker processes (one SUMO each).
    cases : tuple of PaperCase
        Which cases (default all, :func:`select_cases`).

    Returns
    -------
    DataFrame
        :func:`long_table`, as written to ``paper_tables.csv``.
    """
    out_dir = Path(out_dir)
    items = plan_batch([str(p) for p in experiment_paths(cases)], None, out_dir)
    summary = run_batch(items, out_dir, workers=workers)
    run_dirs = {item.experiment.name: item.run_dir for item in items}
    frame = long_table(summary, cases)
    write_csv_atomic(frame, out_dir / "paper_tables.csv")
    write_text_atomic(out_dir / "paper_tables.md", tables_markdown(paper_tables(summary, cases)))
    figure_runs = {c.case: run_dirs[experiment_name(c.case, FIGURE_SENSORS)] for c in cases}
    figures = draw_figures(figure_runs, out_dir / "figures")
    diagnostics = {(c.case, s): case_diagnostics(c, run_dirs[experiment_name(c.case, s)])
                   for c in cases for s in SENSOR_SETTINGS}
    shown = [f for f in PAPER_FIGURES if f.file in figures]
    write_text_atomic(out_dir / "paper_report.md", report_markdown(frame, cases, diagnostics, shown, "figures"))
    return frame
