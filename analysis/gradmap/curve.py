"""The map's accuracy against the number of passes, per route class, with bootstrap bands over segments.

For n in :data:`PASS_COUNTS` (up to the most passes any segment has) the map
is fused again (:func:`analysis.gradmap.fusion.fuse`, σ_e and σ_b held at the
full map's values) from the **first n passes of every segment** in time
order — the map a fleet has once n trucks went by.  Over the segments of a
route class with at least n passes and a designed truth,

    RMSE_c(n) = √( mean_s (m̂_s − truth_s)² ),   bias_c(n) = mean_s (m̂_s − truth_s)   (deg),

and the percentile-bootstrap 95 % band of the RMSE over those segments
(``resamples`` draws of the segments with replacement, seeded).  A segment
belongs to every route class with a route through its edge; the class
``all`` holds every segment once.  Segments of a road are not independent
(an estimator's error on a curve spans several), so the band is narrower
than one over roads would be.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from analysis.gradmap.fusion import FusedMap, FusionSettings, fuse
from analysis.gradmap.network import RoadNetwork

#: Numbers of passes the curve is evaluated at (those up to the most any segment has).
PASS_COUNTS = (1, 2, 3, 5, 10, 20, 50, 100, 200, 500)
#: Bootstrap draws of the bands.
RESAMPLES = 2000
#: The class that holds every segment.
ALL_CLASSES = "all"
#: Columns of ``passes.csv``.
CURVE_COLUMNS = ("route_class", "passes", "n_segments", "rmse_deg", "rmse_ci_low", "rmse_ci_high", "bias_deg",
                 "stated_std_deg")


def first_passes(observations: pd.DataFrame, n: int) -> pd.DataFrame:
    """The measurements of each segment's first ``n`` passes in time order."""
    rank = observations.groupby("segment_row")["t_s"].rank(method="first")
    return observations[rank.to_numpy() <= n]


def bootstrap_rmse(errors: np.ndarray, resamples: int, rng: np.random.Generator) -> tuple[float, float]:
    """Percentile 95 % band of √mean(e²) over ``resamples`` resamplings of ``errors`` with replacement."""
    draws = rng.integers(0, len(errors), size=(resamples, len(errors)))
    rmse = np.sqrt(np.mean(errors[draws] ** 2, axis=1))
    low, high = np.percentile(rmse, [2.5, 97.5])
    return float(low), float(high)


def _class_rows(fused: FusedMap, network: RoadNetwork, n: int) -> pd.DataFrame:
    """Per fused segment with ≥ n passes: route_class (a row per class, and one ``all``), error and stated std, deg."""
    table = fused.segments[fused.segments["passes"] >= n].merge(
        network.segments[["edge", "truth_slope_deg"]], left_on="segment_row", right_index=True)
    table = table[np.isfinite(table["truth_slope_deg"])]
    table = table.assign(error_deg=np.degrees(table["slope_rad"]) - table["truth_slope_deg"],
                         std_deg=np.degrees(table["slope_std_rad"]))
    by_class = table.merge(network.edge_classes, on="edge")
    return pd.concat([by_class, table.assign(route_class=ALL_CLASSES)], ignore_index=True)


def accuracy_against_passes(observations: pd.DataFrame, network: RoadNetwork, full: FusedMap,
                            settings: FusionSettings, resamples: int = RESAMPLES, seed: int = 0) -> pd.DataFrame:
    """The table of ``passes.csv`` (:data:`CURVE_COLUMNS`, module docstring), classes in the network's order."""
    fixed = replace(settings, noise_std_deg=float(np.degrees(full.noise_std_rad)),
                    bias_std_deg=float(np.degrees(full.bias_std_rad)), iterations=0)
    most = int(full.segments["passes"].max())
    rng = np.random.default_rng(seed)
    rows = []
    for n in [n for n in PASS_COUNTS if n <= most]:
        fused = full if n == most else fuse(first_passes(observations, n), network, fixed)
        table = _class_rows(fused, network, n)
        for route_class, group in table.groupby("route_class", sort=False):
            errors = group["error_deg"].to_numpy()
            low, high = bootstrap_rmse(errors, resamples, rng)
            rows.append((route_class, n, len(errors), float(np.sqrt(np.mean(errors**2))), low, high,
                         float(errors.mean()), float(group["std_deg"].mean())))
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS))


def plot_curve(curve: pd.DataFrame, goal_deg: float, title: str, path) -> None:
    """``passes.png``: RMSE against passes (log axes), a line and band per route class (not ``all``), goal dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    from sumo_net.files import write_figure_png

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for route_class, group in curve[curve["route_class"] != ALL_CLASSES].groupby("route_class", sort=False):
        line, = ax.plot(group["passes"], group["rmse_deg"], marker="o", lw=1.6, label=route_class)
        ax.fill_between(group["passes"], group["rmse_ci_low"], group["rmse_ci_high"], color=line.get_color(),
                        alpha=0.15, lw=0)
    ax.axhline(goal_deg, color="grey", ls="--", lw=1, label=f"goal {goal_deg:g}°")
    ax.set(xscale="log", yscale="log", xlabel="passes per segment (the first n in time)",
           ylabel="map RMSE against the designed slope [deg]", title=title)
    plain = FuncFormatter(lambda value, _pos: f"{value:g}")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plain)
        axis.set_minor_formatter(plain)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title="95 % bands: bootstrap over segments", title_fontsize=7)
    fig.tight_layout()
    write_figure_png(fig, path)
