"""The error along a route: binned by station as quantiles over trucks, drawn under the designed slope and curvature.

Per station bin [j·bin_m, (j+1)·bin_m) of a route each truck's mean error
in the bin (:func:`analysis.maps.segments.truck_bin_means`), then over the
trucks the :data:`PROFILE_QUANTILES` (:func:`distance_profile`), which
:func:`plot_along` draws as a median line with a 10–90 % band.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.maps.elevation import MAX_BANDS
from analysis.maps.segments import quantiles_over_trucks
from analysis.metrics.samples import SAMPLE_UNITS
from analysis.report.figures import save_figure

#: The error axis spans this percentile of the bands' |edges| (times the headroom), so one diverging
#: estimator does not flatten the others; the label says when it clips.
ERROR_AXIS_PERCENTILE = 95.0
ERROR_AXIS_HEADROOM = 1.3
#: Quantiles over trucks of each truck's mean error per station bin: lower band, centre line, upper band.
PROFILE_QUANTILES = (0.1, 0.5, 0.9)


def distance_profile(per_truck: list[pd.DataFrame], bin_m: float) -> pd.DataFrame:
    """The error binned by station: per bin [j·bin_m, (j+1)·bin_m) the :data:`PROFILE_QUANTILES` over trucks of
    each truck's mean error in the bin.

    Parameters
    ----------
    per_truck : list of DataFrame
        :func:`analysis.maps.segments.truck_bin_means` of the error in bins of
        ``bin_m``, one per group of trucks (disjoint groups).
    bin_m : float
        Bin width, m.

    Returns
    -------
    DataFrame
        Columns s_mid_m (bin centre), n_samples, n_trucks, q10, q50, q90;
        only bins with samples, in station order.
    """
    profile = quantiles_over_trucks(per_truck, PROFILE_QUANTILES)
    profile.insert(0, "s_mid_m", (profile["bin"].to_numpy() + 0.5) * float(bin_m))
    return profile.drop(columns="bin")


def plot_along(route: str, truth: pd.DataFrame, edge_starts_m: np.ndarray, profiles: dict[str, pd.DataFrame],
               quantity: str, path: Path) -> Path:
    """Draw one route's error along the route to ``path`` (PNG).

    Three panels against station: the designed slope, each estimator's
    binned error (median over trucks of each truck's mean per bin, 10–90 % band for up to
    :data:`analysis.maps.elevation.MAX_BANDS` estimators; the axis clipped at
    :data:`ERROR_AXIS_PERCENTILE` when a few bins reach far beyond it) and
    the designed curvature; thin vertical lines mark edge boundaries.

    Parameters
    ----------
    route : str
    truth : DataFrame
        The route's rows of the truth table.
    edge_starts_m : ndarray
        Station of the start of each of the route's edges.
    profiles : dict
        {variant: :func:`distance_profile`} of the estimators to draw.
    quantity : {"slope", "mass"}
    path : Path
    """
    unit = SAMPLE_UNITS[quantity]
    fig, (slope, error, curvature) = plt.subplots(3, 1, figsize=(13, 8.5), sharex=True, layout="constrained",
                                                  height_ratios=[0.8, 1.4, 0.6])
    s_km = truth["s_m"].to_numpy() / 1000.0
    slope.plot(s_km, truth["slope_deg"], "k-", lw=1.2)
    slope.set(ylabel="designed slope [deg]",
              title=f"{route}: {quantity} error along the route (station s from the route start); "
                    "thin vertical lines: edge boundaries")
    with_bands = len(profiles) <= MAX_BANDS
    for k, (name, profile) in enumerate(profiles.items()):
        colour, style = f"C{k % 10}", "-" if k < 10 else "--"
        s_bins = profile["s_mid_m"] / 1000.0
        if with_bands:
            error.fill_between(s_bins, profile["q10"], profile["q90"], color=colour, alpha=0.15, lw=0)
        error.plot(s_bins, profile["q50"], style, color=colour, lw=1.2, label=name)
    error.axhline(0.0, color="k", lw=0.6)
    drawn = ["q10", "q90"] if with_bands else ["q50"]
    edges = np.abs(np.concatenate([p[drawn].to_numpy().ravel() for p in profiles.values()]))
    limit = ERROR_AXIS_HEADROOM * np.percentile(edges, ERROR_AXIS_PERCENTILE) if edges.size else 0.0
    clipped = limit > 0 and edges.max() > limit
    if clipped:
        error.set_ylim(-limit, limit)
    band = "median, 10–90 % band" if with_bands else "median"
    error.set(ylabel=f"{quantity} error [{unit}]\n({band} over trucks\nof each truck's bin mean"
                     + (", axis clipped)" if clipped else ")"))
    fig.legend(handles=error.get_lines()[: len(profiles)], loc="outside right upper", fontsize=8)
    curvature.plot(s_km, truth["curvature_1pm"] * 1000.0, "-", color="tab:brown", lw=1.0)
    curvature.set(xlabel="station s [km]", ylabel="curvature [1/km]\n(+ left)")
    for ax in (slope, error, curvature):
        ax.grid(alpha=0.3)
        for start in edge_starts_m[1:] / 1000.0:
            ax.axvline(start, color="grey", lw=0.4, alpha=0.5)
    return save_figure(fig, path)
