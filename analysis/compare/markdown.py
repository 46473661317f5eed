"""A variant comparison (:class:`analysis.compare.compare.VariantComparison`) as Markdown: one table per
(quantity, metric) with its figure."""

from __future__ import annotations

from typing import TYPE_CHECKING

import pandas as pd

from analysis.compare.ranking import METRIC_UNITS
from analysis.metrics.registry import METRICS
from analysis.report.document import Document, format_number, format_p

if TYPE_CHECKING:
    from analysis.compare.compare import VariantComparison


def _interval(mean: float, low: float, high: float, sign: str = "") -> str:
    return f"{mean:{sign}.4g} [{low:{sign}.4g}, {high:{sign}.4g}]"


def markdown_rows(rows: pd.DataFrame, confidence: float) -> pd.DataFrame:
    """One (quantity, metric) of the comparison table (:meth:`VariantComparison.rows`) as text cells."""
    level = f"{confidence:.0%}"
    reference = rows["reference"].iloc[0]
    cells = []
    for name, r in rows.iterrows():
        own = name == reference
        cells.append({
            "estimator": f"**{name}**" if own else name,
            "rank": str(r["rank"]),
            "mean rank": f"{r['mean_rank']:.2f}",
            f"mean [{level} CI]": _interval(r["mean"], r["ci_low"], r["ci_high"]),
            "median": format_number(r["median"]),
            f"Δ vs {reference} [{level} CI]": "reference" if own else _interval(
                r["diff_mean"], r["diff_ci_low"], r["diff_ci_high"], "+"),
            "better on": "—" if own else f"{int(r['n_better'])}/{int(r['n_trucks'])}",
            "sign test p (Holm)": "—" if own else f"{format_p(r['sign_test_p'])} ({format_p(r['sign_test_p_holm'])})",
            "Wilcoxon p (Holm)": "—" if own else f"{format_p(r['wilcoxon_p'])} ({format_p(r['wilcoxon_p_holm'])})",
        })
    return pd.DataFrame(cells)


def figure_name(quantity: str, metric: str) -> str:
    """File name of the error-distribution figure of one (quantity, metric)."""
    return f"comparison_{quantity}_{metric}.png"


def add_comparison(doc: Document, result: VariantComparison, level: int = 2, figures: bool = True) -> Document:
    """Append the comparison's tables (one per quantity and metric), with their figures, to ``doc``."""
    for (quantity, metric), values in result.values.items():
        rows = result.rows(quantity, metric)
        n = int(rows["n_trucks"].iloc[0])
        dropped = result.dropped[quantity]
        doc.heading(f"{quantity}: {METRICS[metric].label} per truck [{METRIC_UNITS[quantity]}]", level)
        doc.paragraph(
            f"{n} trucks from {result.n_runs} run(s)"
            + (f" ({dropped} left out: not scored for every variant)" if dropped else "")
            + f"; rank 1 = lowest mean; mean rank = the per-truck rank averaged over trucks; "
            f"Δ = variant − **{rows['reference'].iloc[0]}** per truck (negative: the variant is better), "
            f"better on = trucks where it is; p two-sided, Holm-adjusted over the {len(rows) - 1} comparisons "
            "in parentheses.")
        doc.table(markdown_rows(rows, result.confidence))
        if figures:
            doc.image(figure_name(quantity, metric),
                      f"{quantity} {METRICS[metric].label} per truck by variant, and each variant's "
                      f"per-truck difference to {rows['reference'].iloc[0]}")
    return doc
