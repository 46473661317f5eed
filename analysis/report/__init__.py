"""The run report (report.md, report.html) and its document model and figures.

:mod:`~analysis.report.document`: headings, paragraphs, tables and images rendered as Markdown and HTML
:mod:`~analysis.report.report`: ``report.md`` and ``report.html`` of a run directory
:mod:`~analysis.report.timeseries`: estimate against truth over time for a few representative trucks
"""

from estimators.exports import lazy_exports

__all__ = [
    "Document", "fault_spans", "format_number", "format_p", "map_caption", "representative_trucks", "write_report",
]

__getattr__, __dir__ = lazy_exports(__name__, __all__, {
    "analysis.report.document": ("Document", "format_number", "format_p"),
    "analysis.report.report": ("map_caption", "write_report"),
    "analysis.report.timeseries": ("fault_spans", "representative_trucks"),
})
