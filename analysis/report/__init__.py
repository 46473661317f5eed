"""The run report (report.md, report.html) and its document model and figures.

:mod:`~analysis.report.budget`: the error budget's files: ``budget.csv``, ``budget.md``, a PNG per quantity
:mod:`~analysis.report.document`: headings, paragraphs, tables and images rendered as Markdown and HTML
:mod:`~analysis.report.figures`: a finished figure written as PNG, its layout computed once
:mod:`~analysis.report.report`: ``report.md`` and ``report.html`` of a run directory
:mod:`~analysis.report.timeseries`: estimate against truth over time for a few representative trucks
"""

from estimators.exports import lazy_exports

__all__ = [
    "BUDGET_CSV", "BUDGET_DIR", "BUDGET_MD", "Document", "fault_spans", "figure_name", "format_number", "format_p",
    "map_caption", "representative_trucks", "save_figure", "write_budget", "write_report",
]

__getattr__, __dir__ = lazy_exports(__name__, __all__, {
    "analysis.report.budget": ("BUDGET_CSV", "BUDGET_DIR", "BUDGET_MD", "figure_name", "write_budget"),
    "analysis.report.document": ("Document", "format_number", "format_p"),
    "analysis.report.figures": ("save_figure",),
    "analysis.report.report": ("map_caption", "write_report"),
    "analysis.report.timeseries": ("fault_spans", "representative_trucks"),
})
