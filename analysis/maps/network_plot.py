"""The SUMO network in plan, every edge coloured by a per-edge metric: one panel per estimator.

Edges are drawn from their sumolib shapes (``sumolib.net.readNet(net).getEdges()``,
``edge.getShape()``, the network's x/y in m), so the picture is the network
SUMO drove, also for edges no route uses.  Edges without a value (no scored
sample) are light grey.  All panels of a figure share one colour scale, so
estimators compare by colour:

* error metrics that are ≥ 0 (RMSE, p95 of |e|): a sequential map from 0 to
  the largest value, or a logarithmic one from the smallest to the largest
  value when they span more than :data:`LOG_SCALE_RATIO` (one poor estimator
  would otherwise flatten the rest);
* bias: a diverging map centred at 0, symmetric to ± the largest |bias|;
* counts: a sequential map from 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import sumolib
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm, Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter, NullFormatter

from analysis.report.figures import save_figure

#: A sequential error scale turns logarithmic when its largest value exceeds the smallest this many times.
LOG_SCALE_RATIO = 10.0
#: Colour maps per kind of metric.
SEQUENTIAL_CMAP, DIVERGING_CMAP, COUNT_CMAP = "viridis", "RdBu_r", "cividis"
NO_DATA_COLOUR = "#d3d3d3"
#: Plans wider than this (x span / y span) get two panels per row, else three; a network this wide
#: also gets a detail figure of its densest part, DETAIL_ASPECT times as wide as the network is high.
WIDE_ASPECT = 3.0
DETAIL_ASPECT = 1.4


@dataclass(frozen=True)
class NetworkShapes:
    """Every (non-internal) edge of a SUMO network as a polyline, m, and the network's extent."""

    shapes: dict[str, np.ndarray]

    @classmethod
    def read(cls, net_file: str | Path) -> NetworkShapes:
        """Read the shapes with sumolib."""
        net = sumolib.net.readNet(str(net_file))
        return cls({edge.getID(): np.asarray(edge.getShape(), dtype=float)[:, :2] for edge in net.getEdges()})

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of every shape point, m."""
        points = np.concatenate(list(self.shapes.values()))
        return (float(points[:, 0].min()), float(points[:, 0].max()), float(points[:, 1].min()),
                float(points[:, 1].max()))

    @property
    def aspect(self) -> float:
        """x span / y span of the network."""
        x0, x1, y0, y1 = self.extent
        return (x1 - x0) / max(y1 - y0, 1.0)

    def densest_window(self, width_m: float, spacing_m: float = 10.0) -> tuple[float, float, float, float]:
        """The band [x₀, x₀ + ``width_m``] × (the network's y range) holding the most road length.

        Every shape is resampled every ``spacing_m`` metres along its
        length; x₀ is the sample x that starts the window with the most samples.
        """
        xs = []
        for shape in self.shapes.values():
            along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(shape, axis=0).T))])
            xs.append(np.interp(np.arange(0.0, along[-1] + spacing_m, spacing_m), along, shape[:, 0]))
        x = np.sort(np.concatenate(xs))
        inside = np.searchsorted(x, x + width_m, side="right") - np.arange(len(x))
        start = float(x[np.argmax(inside)])
        _, _, y0, y1 = self.extent
        return start, start + width_m, y0, y1

    def start(self, edge_id: str) -> np.ndarray:
        """First point of an edge."""
        return self.shapes[edge_id][0]

    def end(self, edge_id: str) -> np.ndarray:
        """Last point of an edge."""
        return self.shapes[edge_id][-1]


def colour_scale(values: np.ndarray, kind: str) -> tuple[Normalize, str, str]:
    """The shared colour scale of a figure (module docstring).

    Parameters
    ----------
    values : ndarray
        Every value drawn in the figure (NaN ignored).
    kind : {"error", "signed", "count"}
        ≥ 0 error metric, bias, or count.

    Returns
    -------
    (Normalize, str, str)
        The norm, the colour map name and a note for the colour bar label
        ("" or "log scale").
    """
    finite = np.abs(values[np.isfinite(values)])
    top = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    if kind == "signed":
        return Normalize(-top, top), DIVERGING_CMAP, ""
    if kind == "count":
        return Normalize(0.0, top), COUNT_CMAP, ""
    positive = finite[finite > 0]
    if positive.size and top / positive.min() > LOG_SCALE_RATIO:
        return LogNorm(float(positive.min()), top), SEQUENTIAL_CMAP, "log scale"
    return Normalize(0.0, top), SEQUENTIAL_CMAP, ""


def _two_and_five(value: float, _pos: int) -> str:
    """Label the minor ticks 2·10^k and 5·10^k of a log colour bar, plainly."""
    leading = round(value / 10.0 ** np.floor(np.log10(value)))
    return f"{value:g}" if leading in (2, 5) else ""


def _draw_panel(ax, shapes: NetworkShapes, values: pd.Series, cmap, norm: Normalize,
                route_ends: dict[str, tuple[str, str]]) -> None:
    ids = list(shapes.shapes)
    lines = [shapes.shapes[i] / 1000.0 for i in ids]
    edge_values = values.reindex(ids).to_numpy(dtype=float)
    known = np.isfinite(edge_values)
    ax.add_collection(LineCollection([p for p, k in zip(lines, known) if not k], colors=NO_DATA_COLOUR,
                                     linewidths=2.0, zorder=1))
    ax.add_collection(LineCollection([p for p, k in zip(lines, known) if k], array=edge_values[known],
                                     cmap=cmap, norm=norm, linewidths=3.0, zorder=2))
    for route, (first, last) in route_ends.items():
        start, end = shapes.start(first) / 1000.0, shapes.end(last) / 1000.0
        ax.plot(*start, "k^", ms=7, zorder=3)
        ax.plot(*end, "ks", ms=5, zorder=3)
        ax.annotate(route, end, xytext=(4, 4), textcoords="offset points", fontsize=7, zorder=4,
                    annotation_clip=True)


def plot_network(
    shapes: NetworkShapes,
    panels: dict[str, pd.Series],
    kind: str,
    label: str,
    route_ends: dict[str, tuple[str, str]],
    title: str,
    path: Path,
    window: tuple[float, float, float, float] | None = None,
    mark: tuple[float, float, float, float] | None = None,
) -> Path:
    """Draw the network once per panel, edges coloured by the panel's values, to ``path`` (PNG).

    Parameters
    ----------
    shapes : NetworkShapes
    panels : dict
        {panel title: Series edge_id → value}; edges missing or NaN are grey.
    kind : {"error", "signed", "count"}
        Kind of metric (:func:`colour_scale`).
    label : str
        Colour bar label: metric name and unit.
    route_ends : dict
        {route: (first edge, last edge)}: a marker at each route's start,
        its name at its end.
    title : str
        Figure title.
    path : Path
    window : (x0, x1, y0, y1), optional
        Draw only this part of the network, m (default: all of it).
    mark : (x0, x1, y0, y1), optional
        A dashed box drawn on every panel (the extent of a detail figure), m.
    """
    values = np.concatenate([series.to_numpy(dtype=float) for series in panels.values()])
    norm, cmap_name, note = colour_scale(values, kind)
    cmap = plt.get_cmap(cmap_name)
    x0, x1, y0, y1 = window if window is not None else shapes.extent
    aspect = max(x1 - x0, 1.0) / max(y1 - y0, 1.0)  # a road along one axis is still a figure
    ncols = min(len(panels), 2 if aspect > WIDE_ASPECT else 3)
    nrows = -(-len(panels) // ncols)
    panel_width = (8.0 if aspect > WIDE_ASPECT else 5.5) if ncols > 1 else 12.0
    panel_height = min(6.0, 0.8 + (panel_width - 1.0) / aspect)
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_width * ncols + 1.5, panel_height * nrows + 1.2),
                             squeeze=False, layout="constrained")
    for ax, (name, series) in zip(axes.ravel(), panels.items()):
        _draw_panel(ax, shapes, series, cmap, norm, route_ends)
        if mark is not None:
            ax.add_patch(Rectangle((mark[0] / 1000.0, mark[2] / 1000.0), (mark[1] - mark[0]) / 1000.0,
                                   (mark[3] - mark[2]) / 1000.0, fill=False, ls="--", lw=0.8, ec="k", zorder=4))
        if window is not None:
            ax.set(xlim=(x0 / 1000.0, x1 / 1000.0), ylim=(y0 / 1000.0 - 0.05, y1 / 1000.0 + 0.05))
        else:
            ax.autoscale()
            ax.margins(0.04)
        ax.set(aspect="equal", xlabel="x [km]", ylabel="y [km]", title=name)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    legend = [Line2D([], [], color=NO_DATA_COLOUR, lw=2.0, label="no scored samples"),
              Line2D([], [], color="k", marker="^", ls="", label="route start"),
              Line2D([], [], color="k", marker="s", ls="", ms=5, label="route end (labelled)")]
    if mark is not None:
        legend.append(Line2D([], [], color="k", ls="--", lw=0.8, label="detail figure"))
    axes[0, 0].legend(handles=legend, loc="best", fontsize=7, framealpha=0.9)
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=axes.ravel().tolist(), shrink=0.8,
                       label=label + (f" ({note})" if note else ""))
    bar.ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _pos: f"{value:g}"))
    bar.ax.yaxis.set_minor_formatter(FuncFormatter(_two_and_five) if isinstance(norm, LogNorm) else NullFormatter())
    fig.suptitle(title)
    return save_figure(fig, path)
