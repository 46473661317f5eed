"""Figures of a variant comparison: the per-truck metric of every variant, and its paired difference.

Left panel: one horizontal box per variant (median, quartiles, whiskers at
1.5 IQR) with every truck as a dot, variants in rank order (best on top), on
a log axis when the values span a decade or more (max / min ≥ 10).  Right
panel, same rows: each truck's difference d_i = x_{v,i} − x_{r,i} to the
reference r (dots left of the zero line: the variant is better on that truck),
with the mean difference and its bootstrap CI as a bar; when the differences
span a decade or more (max |d| ≥ 10 × the median nonzero |d|) that axis is
symmetric-logarithmic, linear within ± the median nonzero |d|.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from analysis.report.figures import save_figure

#: Spread of the values (max / min) from which the metric axis is logarithmic.
LOG_AXIS_RATIO = 10.0
#: Colours (colour-blind safe): better / worse than the reference, the reference, trucks, boxes.
BETTER, WORSE, REFERENCE, TRUCK, BOX = "#0072B2", "#D55E00", "#E69F00", "#333333", "#BBBBBB"


def spans_decades(values: np.ndarray) -> bool:
    """True when every value is positive and max / min ≥ :data:`LOG_AXIS_RATIO`."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    return x.size > 0 and x.min() > 0 and x.max() / x.min() >= LOG_AXIS_RATIO


def symlog_threshold(differences: np.ndarray) -> float | None:
    """The linear range ± t of a symmetric-log difference axis (module docstring), None for a linear axis."""
    a = np.abs(np.asarray(differences, dtype=float))
    a = a[np.isfinite(a) & (a > 0)]
    if a.size == 0:
        return None
    t = float(np.median(a))
    return t if a.max() >= LOG_AXIS_RATIO * t else None


def _log_ticks(axis: plt.Axes) -> None:
    axis.set_xscale("log")
    axis.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    axis.xaxis.set_minor_formatter(NullFormatter())


def _jitter(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.18, 0.18, n)


def plot_comparison(values: pd.DataFrame, rows: pd.DataFrame, metric: str, unit: str, quantity: str,
                    path: str | Path, confidence: float = 0.95) -> Path:
    """Draw the two panels (module docstring) to ``path`` (PNG).

    Parameters
    ----------
    values : DataFrame
        Trucks × variants, columns in rank order (best first).
    rows : DataFrame
        The comparison rows of this (quantity, metric), indexed by estimator,
        with ``reference``, ``diff_mean``, ``diff_ci_low``, ``diff_ci_high``.
    metric, unit, quantity : str
        Axis labels and title.
    path : path
    confidence : float
        Level of the CIs in ``rows`` (for the title).
    """
    names = list(values.columns)
    reference = rows["reference"].iloc[0]
    y = np.arange(len(names))[::-1]  # best on top
    x = values.to_numpy(dtype=float)
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 1.6 + 0.42 * len(names)), sharey=True,
                                      gridspec_kw={"width_ratios": [1.1, 1]})
    fig.suptitle(f"{quantity}: {metric} per truck, {len(x)} trucks, variants by rank (best on top)", fontsize=11)
    left.boxplot([x[:, j] for j in range(len(names))], positions=y, orientation="horizontal", widths=0.6,
                 showfliers=False, patch_artist=True, boxprops={"facecolor": BOX, "alpha": 0.6},
                 medianprops={"color": "black"})
    for j, name in enumerate(names):
        left.scatter(x[:, j], y[j] + _jitter(len(x), j), s=9, alpha=0.7,
                     color=REFERENCE if name == reference else TRUCK, zorder=3)
    log = spans_decades(x)
    if log:
        _log_ticks(left)
    left.set_xlabel(f"{metric} per truck [{unit}]" + (" — log scale" if log else ""))
    left.set_yticks(y, [f"{k + 1}. {name}" for k, name in enumerate(names)])
    left.set_title("dots = trucks; boxes: median, quartiles, whiskers 1.5 IQR", fontsize=9)
    left.grid(axis="x", alpha=0.3, which="major")

    differences = x - values[reference].to_numpy(dtype=float)[:, None]
    right.axvline(0.0, color="black", lw=1)
    for j, name in enumerate(names):
        if name == reference:
            right.text(0.0, y[j], "  reference", va="center", ha="left", color=REFERENCE, fontsize=9)
            continue
        d = differences[:, j]
        right.scatter(d, y[j] + _jitter(len(d), j), s=9, alpha=0.6, color=np.where(d < 0, BETTER, WORSE), zorder=3)
        r = rows.loc[name]
        right.errorbar(r["diff_mean"], y[j], xerr=[[r["diff_mean"] - r["diff_ci_low"]],
                                                   [r["diff_ci_high"] - r["diff_mean"]]],
                       fmt="D", color="black", ms=5, capsize=4, zorder=4)
    threshold = symlog_threshold(differences)
    if threshold is not None:
        right.set_xscale("symlog", linthresh=threshold)
        right.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    right.set_xlabel(f"variant − {reference} per truck [{unit}]"
                     + (f"\nsymmetric log scale, linear within ±{threshold:.2g}" if threshold is not None else ""))
    right.set_title(f"paired: blue = variant better on that truck, vermilion = worse; ◆ mean, {confidence:.0%} CI",
                    fontsize=9)
    right.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, dpi=110)
