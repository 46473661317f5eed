"""The replication of Liu 2025: its experiments, tables, figures, diagnostics and report.

:mod:`~runner.paper.cases`: the paper's cases: published values, experiments, figures
:mod:`~runner.paper.diagnostics`: measurements of where the replication differs from the paper
:mod:`~runner.paper.figures`: figures like the paper's, drawn from a recorded run
:mod:`~runner.paper.report`: ``paper_report.md``: the replication against the paper
:mod:`~runner.paper.run`: ``massgrade paper``: run, tabulate, redraw, report
:mod:`~runner.paper.tables`: the paper's tables from the pooled summary
"""

from runner.paper.cases import (
    EXTRA_COLUMNS, LONG_COLUMNS, PAPER_CASES, PAPER_FIGURES, PAPER_TABLE_3, PAPER_TABLE_5, SENSOR_SETTINGS,
    experiment_name, experiment_paths, select_cases,
)
from runner.paper.diagnostics import huber_residuals, mass_diagnostics, slope_diagnostics
from runner.paper.figures import (
    ELAPSED, flag_windows, mass_figure, mass_figure_data, mode_figure, mode_figure_data, slope_figure,
    slope_figure_data, truck_trace, truck_with_load,
)
from runner.paper.report import differences, report_markdown
from runner.paper.run import run_paper
from runner.paper.tables import case_table, long_table, paper_tables, tables_markdown

__all__ = [
    "ELAPSED", "EXTRA_COLUMNS", "LONG_COLUMNS", "PAPER_CASES", "PAPER_FIGURES", "PAPER_TABLE_3", "PAPER_TABLE_5",
    "SENSOR_SETTINGS", "case_table", "differences", "experiment_name", "experiment_paths", "flag_windows",
    "huber_residuals", "long_table", "mass_diagnostics", "mass_figure", "mass_figure_data", "mode_figure",
    "mode_figure_data", "paper_tables", "report_markdown", "run_paper", "select_cases", "slope_diagnostics",
    "slope_figure", "slope_figure_data", "tables_markdown", "truck_trace", "truck_with_load",
]
