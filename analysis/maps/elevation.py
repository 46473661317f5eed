"""Elevation profile of a route: true altitude against the altitude an estimator's slope implies.

With s the horizontal station along the route and β the road slope, the
altitude is

    z(s) = z(s₀) + ∫_{s₀}^{s} tan β(u) du.

Per route segment j ([j·L, (j+1)·L), :mod:`analysis.maps.segments`) each truck
that drove it gives its mean slope estimate β̄_{j,t}; the fleet's estimate
of the segment is the median over trucks, β̂_j = median_t β̄_{j,t}, with the
10 % and 90 % quantiles over trucks as its band.  A road engineer reads the
integrated profile

    ẑ(s_{j+1}) = ẑ(s_j) + tan β̂_j · L,

started at the true altitude at the start of every run of consecutive
segments with data (a segment no truck was scored on breaks the line).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.maps.segments import quantiles_over_trucks
from analysis.report.figures import save_figure

#: Quantiles over trucks of a segment's slope estimate: lower band, centre, upper band.
TRUCK_QUANTILES = (0.1, 0.5, 0.9)
#: With more estimators than this the slope panel draws only the medians (bands would hide each other).
MAX_BANDS = 4


def segment_slope_bands(per_truck: list[pd.DataFrame], length_m: float) -> pd.DataFrame:
    """Per segment the :data:`TRUCK_QUANTILES` over trucks of each truck's mean slope (module docstring).

    Parameters
    ----------
    per_truck : list of DataFrame
        :func:`analysis.maps.segments.truck_bin_means` of one route's slope (an
        estimate, or ``true.slope_rad``; rad) in bins of ``length_m``, one
        per group of trucks (disjoint groups).
    length_m : float
        Segment length L, m.

    Returns
    -------
    DataFrame
        One row per segment with samples, in station order: segment,
        s_start_m, n_trucks and q10, q50, q90 (rad); none for a route no
        truck was scored on.
    """
    bands = quantiles_over_trucks(per_truck, TRUCK_QUANTILES).rename(columns={"bin": "segment"})
    bands.insert(1, "s_start_m", bands["segment"].to_numpy() * float(length_m))
    return bands.drop(columns="n_samples")


def segment_altitude(segment: np.ndarray, slope_rad: np.ndarray, length_m: float,
                     s_true_m: np.ndarray, z_true_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ẑ at the segment boundaries (module docstring), with NaN between runs of consecutive segments.

    Parameters
    ----------
    segment : ndarray of int
        Segment indices j with an estimate, increasing.
    slope_rad : ndarray
        β̂_j of each.
    length_m : float
        L, m.
    s_true_m, z_true_m : ndarray
        The true profile (truth table); each run starts at its interpolated z.

    Returns
    -------
    (ndarray, ndarray)
        Stations and altitudes, m, ready to plot: per run the boundaries
        j·L … (j_last + 1)·L, runs separated by one NaN point.
    """
    segment = np.asarray(segment, dtype=np.int64)
    breaks = np.flatnonzero(np.diff(segment) != 1) + 1
    s_parts, z_parts = [], []
    for rows in np.split(np.arange(len(segment)), breaks):
        if not len(rows):
            continue
        s = np.concatenate([[segment[rows[0]]], segment[rows] + 1]) * length_m
        z0 = float(np.interp(s[0], s_true_m, z_true_m))
        z = z0 + np.concatenate([[0.0], np.cumsum(np.tan(slope_rad[rows]) * length_m)])
        s_parts += [s, [np.nan]]
        z_parts += [z, [np.nan]]
    if not s_parts:
        return np.array([]), np.array([])
    return np.concatenate(s_parts[:-1]), np.concatenate(z_parts[:-1])


def plot_elevation(route: str, truth: pd.DataFrame, bands: dict[str, pd.DataFrame], length_m: float,
                   path: Path) -> Path:
    """Draw one route's elevation profile to ``path`` (PNG).

    Three panels against station: the true altitude z(s) and each
    estimator's ẑ (:func:`segment_altitude` of its median slope); ẑ − z at
    the segment boundaries; the designed slope and each estimator's median
    slope per segment with its 10–90 % band over trucks (bands for up to
    :data:`MAX_BANDS` estimators).

    Parameters
    ----------
    route : str
    truth : DataFrame
        The route's rows of the truth table (s_m, z_m, slope_deg).
    bands : dict
        {estimator: :func:`segment_slope_bands` of its slope on this route}.
    length_m : float
        Segment length L, m.
    path : Path
    """
    designed = truth.drop_duplicates("s_m")
    s_true, z_true = designed["s_m"].to_numpy(), designed["z_m"].to_numpy()
    fig, (altitude, drift, slope) = plt.subplots(3, 1, figsize=(13, 10), sharex=True, layout="constrained",
                                                 height_ratios=[1.2, 0.8, 1.0])
    altitude.plot(s_true / 1000.0, z_true, "k-", lw=2.0, label="truth (designed road)")
    slope.plot(s_true / 1000.0, designed["slope_deg"], "k-", lw=1.5, label="truth (designed road)")
    with_bands = len(bands) <= MAX_BANDS
    for k, (name, band) in enumerate(bands.items()):
        colour = f"C{k % 10}"
        style = "-" if k < 10 else "--"
        s_hat, z_hat = segment_altitude(band["segment"].to_numpy(), band["q50"].to_numpy(), length_m, s_true, z_true)
        altitude.plot(s_hat / 1000.0, z_hat, style, color=colour, lw=1.2, label=name)
        drift.plot(s_hat / 1000.0, z_hat - np.interp(s_hat, s_true, z_true), style, color=colour, lw=1.2, label=name)
        s_mid = (band["s_start_m"].to_numpy() + 0.5 * length_m) / 1000.0
        if with_bands:
            slope.fill_between(s_mid, np.degrees(band["q10"]), np.degrees(band["q90"]), color=colour, alpha=0.18,
                               lw=0, step="mid")
        slope.step(s_mid, np.degrees(band["q50"]), style, where="mid", color=colour, lw=1.0, label=name)
    drift.axhline(0.0, color="k", lw=0.6)
    altitude.set(ylabel="altitude z [m]",
                 title=f"{route}: altitude integrated from the median slope estimate over trucks per {length_m:g} m "
                       "segment,\nstarted at the true altitude where the scored samples begin (gaps: no scored truck)")
    drift.set(ylabel="altitude error ẑ − z [m]")
    band_note = "median over trucks, 10–90 % band" if with_bands else "median over trucks"
    slope.set(xlabel="station s [km] (horizontal distance from the route start)", ylabel="slope [deg]",
              title=f"slope per {length_m:g} m segment: truth vs estimate ({band_note} of each truck's segment mean)")
    for ax in (altitude, drift, slope):
        ax.grid(alpha=0.3)
    fig.legend(handles=altitude.get_lines(), loc="outside right upper", fontsize=8)
    return save_figure(fig, path)
