"""Plan view and elevation profile of every route of a scenario, as PNG (``massgrade net show``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from sumo_net.files import write_figure_png
from sumo_net.scenario import Scenario


def show_scenario(directory: str | Path, out_png_dir: str | Path) -> list[Path]:
    """Draw one PNG per route: plan view coloured by grade, and elevation and grade vs distance.

    Parameters
    ----------
    directory : path
        A directory written by :func:`~sumo_net.scenario.build_scenario`.
    out_png_dir : path
        Created if missing; files are ``<name>.<route>.png`` plus
        ``<name>.overview.png`` (all routes in plan).

    Returns
    -------
    list of Path
        The written PNG files, overview first.
    """
    scenario = Scenario.from_dir(directory)
    truth = pd.read_csv(scenario.truth_csv)
    out = Path(out_png_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [_overview(scenario.name, truth, out / f"{scenario.name}.overview.png")]
    for route, group in truth.groupby("route", sort=False):
        written.append(_route_figure(scenario.name, route, group, out / f"{scenario.name}.{route}.png"))
    return written


def _overview(name: str, truth: pd.DataFrame, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(12, 4.5))
    for route, group in truth.groupby("route", sort=False):
        ax.plot(group["x_m"] / 1000, group["y_m"] / 1000, lw=1.5, label=route)
    ax.set(xlabel="x [km]", ylabel="y [km]", title=f"{name}: routes in plan", aspect="equal")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _route_figure(name: str, route: str, group: pd.DataFrame, path: Path) -> Path:
    fig, (plan, profile) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1, 1.4]})
    points = plan.scatter(group["x_m"], group["y_m"], c=group["grade_pct"], cmap="coolwarm", s=2, vmin=-10, vmax=10)
    plan.plot(group["x_m"].iloc[0], group["y_m"].iloc[0], "k^", ms=8, label="start")
    plan.set(xlabel="x [m]", ylabel="y [m]", title=f"{route}: plan (colour = grade)", aspect="equal")
    plan.legend(loc="best")
    fig.colorbar(points, ax=plan, label="grade [%]", shrink=0.8)
    s_km = group["s_m"] / 1000
    profile.plot(s_km, group["z_m"], "k-", lw=1.5)
    profile.set(xlabel="distance along route [km]", ylabel="elevation [m]", title=f"{name} / {route}: elevation and grade")
    grade_axis = profile.twinx()
    grade_axis.plot(s_km, group["grade_pct"], "C3-", lw=0.8)
    grade_axis.set_ylabel("grade [%]", color="C3")
    profile.grid(alpha=0.3)
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    return write_figure_png(fig, path)
