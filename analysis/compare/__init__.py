"""Variants against each other over trucks: ranks, CIs, paired tests and their figures.

:mod:`~analysis.compare.compare`: variants against each other over trucks: tables with CIs and ranks, paired tests, Holm
:mod:`~analysis.compare.distributions`: figures: every variant's per-truck metric and its paired difference
:mod:`~analysis.compare.markdown`: a comparison as Markdown: one table per quantity and metric, with its figure
:mod:`~analysis.compare.paired`: two variants over trucks: mean difference with a bootstrap CI, sign and Wilcoxon tests
:mod:`~analysis.compare.ranking`: per-truck metric tables, the ranking over trucks, every variant against a reference
"""

from analysis.compare.compare import (
    TABLE_COLUMNS, VariantComparison, compare_runs, compare_variants, format_comparison, paired_rmse, pooled_summary,
    read_summary, run_compare, write_comparison,
)
from analysis.compare.markdown import add_comparison
from analysis.compare.paired import PairedComparison, holm_adjust, sign_test_p, wilcoxon_p
from analysis.compare.ranking import METRIC_UNITS, paired_against, rank_variants, truck_values

__all__ = [
    "METRIC_UNITS", "TABLE_COLUMNS", "PairedComparison", "VariantComparison", "add_comparison", "compare_runs",
    "compare_variants", "format_comparison", "holm_adjust", "paired_against", "paired_rmse", "pooled_summary",
    "rank_variants", "read_summary", "run_compare", "sign_test_p", "truck_values", "wilcoxon_p", "write_comparison",
]
