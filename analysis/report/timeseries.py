"""Estimate against truth over time for a few representative trucks.

For a truck the figure has two panels against SUMO time t: the true mass and
each mass variant's estimate (tonnes), and the true road slope and each slope
variant's estimate (degrees).  Samples where any ``fault.*`` flag of the run
is set are shaded (a one-sample outlier as a thin band one recording step
wide, also marked by a tick on the top edge so it stays visible), and a dashed
line marks the end of the scoring warm-up.  Each panel's y range is the 1–99 %
range of the plotted values after the warm-up, widened by a quarter on each
side, so an estimator's start-up transient does not flatten the rest (the
label says so).

The representative trucks (:func:`representative_trucks`) are those with the
median and the largest value of one per-truck metric (e.g. the best slope
variant's RMSE).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.rundir import (
    estimate_column, fault_columns, read_experiment, read_steps, read_trucks, step_columns, true_column,
    truck_row_counts,
)
from analysis.report.figures import save_figure

#: Quantiles of the plotted values (after the warm-up) that set a panel's y range, and the padding.
Y_QUANTILES, Y_PADDING = (0.01, 0.99), 0.25
#: Panel per quantity: estimate suffix, truth column, scale to the plotted unit, axis label.
PANELS = {
    "mass": ("mass_kg", true_column("mass_kg"), 1e-3, "mass [t]"),
    "slope": ("slope_rad", true_column("slope_rad"), float(np.degrees(1.0)), "road slope [deg]"),
}


def representative_trucks(metric: pd.Series) -> dict[str, str]:
    """{"median": truck, "worst": truck} of a per-truck metric indexed by truck id (one entry if they coincide).

    The median truck is the one whose value is closest to the median (the
    lower of two for an even count: ``np.argsort`` position ⌊(n − 1)/2⌋).
    """
    if metric.empty:
        raise ValueError("no trucks to choose from")
    order = metric.sort_values(kind="stable")
    chosen = {"median": str(order.index[(len(order) - 1) // 2]), "worst": str(order.index[-1])}
    return chosen if chosen["median"] != chosen["worst"] else {"median": chosen["median"]}


def fault_spans(t_s: np.ndarray, active: np.ndarray, step_s: float) -> list[tuple[float, float]]:
    """The [start, end) time spans of consecutive active samples, each end one step after its last sample."""
    flags = np.asarray(active, dtype=bool)
    if not flags.any():
        return []
    edges = np.diff(np.r_[0, flags.astype(np.int8), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t_s[a]), float(t_s[b]) + step_s) for a, b in zip(starts, ends)]


def _y_range(values: list[np.ndarray]) -> tuple[float, float] | None:
    x = np.concatenate([v[np.isfinite(v)] for v in values])
    if x.size == 0:
        return None
    low, high = np.quantile(x, Y_QUANTILES)
    pad = Y_PADDING * max(high - low, 1e-6 * max(abs(high), 1.0))
    return float(low - pad), float(high + pad)


def plot_truck(steps: pd.DataFrame, truck_id: str, variants: dict[str, list[str]], warmup_s: float, step_s: float,
               title: str, path: str | Path) -> Path:
    """Draw one truck's estimates against truth (module docstring) to ``path`` (PNG).

    Parameters
    ----------
    steps : DataFrame
        The truck's recorded steps in time order: ``t_s``, the truth and
        estimate columns of the variants, any ``fault.*`` flags.
    variants : dict
        {quantity: [variant, ...]} to draw; a quantity with no variants gets no panel.
    warmup_s : float
        Scoring warm-up after the truck's first step.
    step_s : float
        Recording step (width of a one-sample fault band).
    """
    panels = [q for q in PANELS if variants.get(q)]
    t = steps["t_s"].to_numpy(dtype=float)
    scored = t >= t[0] + warmup_s
    faults = fault_columns(list(steps.columns))
    active = steps[faults].to_numpy(dtype=bool).any(axis=1) if faults else np.zeros(len(t), bool)
    spans = fault_spans(t, active, step_s)
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, 1.2 + 2.6 * len(panels)), sharex=True, squeeze=False)
    for axis, quantity in zip(axes[:, 0], panels):
        suffix, truth, scale, label = PANELS[quantity]
        true = steps[truth].to_numpy(dtype=float) * scale
        axis.plot(t, true, color="black", lw=2.0, label="truth", zorder=3)
        drawn = [true[scored]]
        for variant in variants[quantity]:
            estimate = steps[f"{variant}.{suffix}"].to_numpy(dtype=float) * scale
            axis.plot(t, estimate, lw=1.0, label=variant)
            drawn.append(estimate[scored])
        limits = _y_range(drawn)
        if limits is not None:
            axis.set_ylim(*limits)
        for start, end in spans:
            axis.axvspan(start, end, color="tab:red", alpha=0.25, lw=0)
        if spans:
            axis.plot([s for s, _ in spans], np.full(len(spans), 1.0), "v", color="tab:red", ms=5, clip_on=False,
                      transform=axis.get_xaxis_transform(), label="fault active", zorder=4)
        axis.axvline(t[0] + warmup_s, color="grey", ls="--", lw=1, label="end of scoring warm-up")
        axis.set_ylabel(label + "\n(y range: 1–99 % after warm-up)")
        axis.grid(alpha=0.3)
        axis.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[-1, 0].set_xlabel("SUMO time t [s]")
    axes[0, 0].set_title(title, fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def write_truck_figures(run_dir: str | Path, trucks: dict[str, str], variants: dict[str, list[str]],
                        out_dir: str | Path, caption: str) -> list[Path]:
    """Read the run's steps of ``trucks`` ({role: truck id}; only their rows) and draw one figure per truck into
    ``out_dir``.

    Parameters
    ----------
    run_dir : path
    trucks : dict
        {role (e.g. "median"): truck id}, from :func:`representative_trucks`.
    variants : dict
        {quantity: [variant, ...]}.
    out_dir : path
        Figures ``timeseries_<truck>.png``.
    caption : str
        What the roles refer to (in each figure's title, e.g. "slope RMSE of imm_ckf_tuned").

    Raises
    ------
    ValueError
        A truck that the run did not record.
    """
    run_dir = Path(run_dir)
    meta = read_experiment(run_dir)
    step_s = float(meta["run"]["step_s"]) * int(meta["run"].get("record_every", 1))
    recorded = step_columns(run_dir)
    columns = ["t_s", "truck_id", *(PANELS[q][1] for q in PANELS if variants.get(q))]
    columns += [estimate_column(v, PANELS[q][0]) for q, names in variants.items() for v in names]
    columns += fault_columns(recorded)
    owner = read_trucks(run_dir).set_index("vehicle_id")["truck_id"].astype(str)   # a trip's truck
    wanted = list(dict.fromkeys(owner.get(trip, trip) for trip in trucks.values()))
    steps = read_steps(run_dir, list(dict.fromkeys(columns)), trucks=wanted)
    ids = steps["truck_id"].astype(str).to_numpy()
    written = []
    for role, truck in trucks.items():
        rows = steps[ids == truck].sort_values("t_s", kind="stable")
        if rows.empty:
            recorded_trucks = truck_row_counts(run_dir).index
            raise ValueError(f"{run_dir}: truck {truck!r} has no recorded steps; recorded: "
                             f"{', '.join(sorted(recorded_trucks)[:20])}")
        written.append(plot_truck(rows, truck, variants, float(meta["scoring"]["warmup_s"]), step_s,
                                  f"{truck}: the {role} truck by {caption}", Path(out_dir) / f"timeseries_{truck}.png"))
    return written
