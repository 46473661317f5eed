"""Figures like Liu 2025's Figs. 6-9, 11, 13, 15 and 16, drawn from a recorded run.

Each figure shows one truck of a run over the time since it departed,
t' = t − t_first(truck) (the paper's runs start at 0 s, and the bench's
faults are timed from departure):

* :func:`mass_figure` -- mass estimates m̂(t') against the true mass m
  (Figs. 6-9), the one-sample outliers as vertical lines and the gear
  shifts (traction interrupted) as grey bands;
* :func:`slope_figure` -- slope estimates β̂(t') against the true slope β
  in degrees, one panel per group of filters (Figs. 11, 13, 15), the noise
  bursts shaded red, the straight stretches (the "straight" motion label
  of :class:`analysis.metrics.conditions.DrivingConditions`) shaded green, and
  below them the front road-wheel angle δ (the paper's Figs. 10, 12, 14);
* :func:`mode_figure` -- the IMM mode probabilities μ_kinematic(t') and
  μ_dynamic(t') (Fig. 16) with the same shading and the braking (grey:
  the dynamic model has no traction input then).

Everything plotted comes from the run's files (:func:`truck_trace`); the
windows are runs of a recorded flag (:func:`flag_windows`).  Nothing here
runs SUMO.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from analysis.metrics.conditions import LABEL_COLUMNS, DrivingConditions
from analysis.rundir import (
    ALL_FAULTS, TRUCKS_FILE, estimate_column, estimate_variant, expand_faults, fault_column, read_experiment,
    read_steps, read_trucks, step_columns, true_column,
)
from analysis.metrics.samples import truck_facts
from sumo_net.files import write_figure_png

#: Time since the truck's first recorded step, s (the x axis of every figure).
ELAPSED = "t_since_departure_s"
#: Step columns :func:`straight_mask` reads (those of the driving-condition labels).
MOTION_COLUMNS = [*LABEL_COLUMNS, true_column("slope_rad")]
#: Fault flags drawn as instants (one-sample outliers) and as windows (bursts), by prefix of the fault name.
OUTLIER_PREFIX, BURST_PREFIX = fault_column("outlier"), fault_column("burst")
#: Plot colours: truth, then the estimators in order.
TRUTH_STYLE = {"color": "black", "lw": 1.6}
ESTIMATOR_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
#: Colour and opacity of each kind of shaded window.
WINDOW_STYLES = {"warmup": ("tab:blue", 0.1), "shift": ("grey", 0.25), "straight": ("tab:green", 0.12),
                 "burst": ("red", 0.15), "braking": ("grey", 0.2)}
#: Readable names of the variants in legends.
LABELS = {"ffrls": "FFRLS", "mffrls": "MFFRLS", "mffrls_offset": "MFFRLS + offset", "rls_mf": "RLS-MF",
          "ckf_kinematic": "CKF kinematic", "ckf_dynamic": "CKF dynamic", "ekf_kinematic": "EKF kinematic",
          "ekf_dynamic": "EKF dynamic", "imm_ckf": "IMM-CKF"}


def line_style(variant: str) -> str:
    """Dashed for the EKFs (they lie on their CKF twins almost everywhere), solid otherwise."""
    return "--" if variant.startswith("ekf_") else "-"


def label(variant: str) -> str:
    """Legend name of a variant (``_tuned`` variants: the name and "(tuned)")."""
    base = variant.removesuffix("_tuned")
    return LABELS.get(base, base) + (" (tuned)" if variant.endswith("_tuned") else "")


def truck_with_load(run_dir: str | Path, load_kg: float) -> str:
    """The id of the run's only truck carrying ``load_kg``.

    Raises
    ------
    ValueError
        No truck, or several, with that load (the message lists the run's loads).
    """
    trucks = read_trucks(Path(run_dir))
    match = trucks.loc[np.isclose(trucks["load_kg"], load_kg), "truck_id"]
    if len(match) != 1:
        raise ValueError(f"{run_dir}: {TRUCKS_FILE}: {len(match)} trucks with load_kg = {load_kg!r} (need one; "
                         f"loads: {sorted(trucks['load_kg'].tolist())})")
    return str(match.iloc[0])


def truck_trace(run_dir: str | Path, truck_id: str, columns: list[str]) -> pd.DataFrame:
    """One truck's recorded steps in time order, with :data:`ELAPSED` added.

    Parameters
    ----------
    run_dir : path
    truck_id : str
    columns : list of str
        Step columns wanted; ``fault.*`` stands for every recorded fault flag.

    Raises
    ------
    ValueError
        A column that is not recorded, or a truck with no steps (lists what the run has).
    """
    recorded = step_columns(Path(run_dir))
    wanted = ["t_s", "truck_id", *expand_faults(columns, recorded)]
    missing = [c for c in dict.fromkeys(wanted) if c not in recorded]
    if missing:
        raise ValueError(f"{run_dir}: step column(s) {', '.join(missing)} not recorded")
    trace = read_steps(Path(run_dir), list(dict.fromkeys(wanted)), trucks=[truck_id])
    trace = trace.sort_values("t_s").reset_index(drop=True)
    if trace.empty:
        raise ValueError(f"{run_dir}: no steps of truck {truck_id!r} (trucks: "
                         f"{', '.join(sorted(read_trucks(run_dir)['truck_id'].astype(str)))})")
    return trace.assign(**{ELAPSED: trace["t_s"] - trace["t_s"].iloc[0]})


def flag_windows(elapsed_s: np.ndarray, flag: np.ndarray, step_s: float) -> list[tuple[float, float]]:
    """The runs of consecutive True samples as [start, end) windows in time.

    A run of samples at t_i … t_j becomes (t_i, t_j + ``step_s``), so a
    one-sample flag spans one step.
    """
    flag = np.asarray(flag, dtype=bool)
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(elapsed_s[a]), float(elapsed_s[b]) + step_s) for a, b in zip(starts, ends)]


def straight_mask(run_dir: str | Path, trace: pd.DataFrame) -> tuple[np.ndarray, str]:
    """Samples of ``trace`` (holding :data:`MOTION_COLUMNS`) driven straight, and that label's name.

    Straight is the first ("straight …") motion label of
    :class:`analysis.metrics.conditions.DrivingConditions`, so the figures shade
    what ``massgrade conditions`` calls straight.
    """
    facts = truck_facts(Path(run_dir))
    ids = trace["truck_id"].astype(str)
    steps = trace.assign(truck_class=ids.map(facts["truck_class"]).to_numpy(),
                         load_share=ids.map(facts["load_share"]).to_numpy())
    motion = DrivingConditions().labels(steps)["motion"]
    straight = str(motion.cat.categories[0])
    return (motion == straight).to_numpy(), straight


def _step_s(trace: pd.DataFrame) -> float:
    return float(np.median(np.diff(trace[ELAPSED].to_numpy()))) if len(trace) > 1 else 0.0


def _fault_windows(trace: pd.DataFrame, prefix: str) -> list[tuple[float, float]]:
    flags = [c for c in trace.columns if c.startswith(prefix)]
    active = trace[flags].to_numpy(dtype=bool).any(axis=1) if flags else np.zeros(len(trace), bool)
    return flag_windows(trace[ELAPSED].to_numpy(), active, _step_s(trace))


def outlier_instants(trace: pd.DataFrame) -> list[float]:
    """Start times t' of the recorded one-sample outliers (any ``fault.outlier*`` flag)."""
    return [start for start, _end in _fault_windows(trace, OUTLIER_PREFIX)]


def burst_windows(trace: pd.DataFrame) -> list[tuple[float, float]]:
    """Windows t' of the recorded noise bursts (any ``fault.burst*`` flag)."""
    return _fault_windows(trace, BURST_PREFIX)


def _shade(ax, data: FigureData, kinds: tuple[str, ...], legend: bool = True) -> None:
    """Shade the ``kinds`` of windows of ``data`` (:data:`WINDOW_STYLES`), each named once in the legend."""
    for kind in kinds:
        if kind not in data.windows:
            continue
        text, windows = data.windows[kind]
        colour, alpha = WINDOW_STYLES[kind]
        for k, (start, end) in enumerate(windows):
            ax.axvspan(start, end, color=colour, alpha=alpha, lw=0, label=text if legend and k == 0 else None)


def _mark_outliers(ax, instants: list[float]) -> None:
    for k, t in enumerate(instants):
        ax.axvline(t, color="red", ls=":", lw=1.2, label="sensor outlier" if k == 0 else None)


def _legend_outside(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, framealpha=0.9)


def _save(fig, path: Path) -> Path:
    return write_figure_png(fig, path, dpi=110)


@dataclass(frozen=True)
class FigureData:
    """What one figure plots, in the units of its axes.

    Attributes
    ----------
    elapsed_s : ndarray
        x: time since departure, s.
    truth : ndarray or None
        The true value (mass in t, slope in degrees), None for mode probabilities.
    series : dict
        {step column: plotted values} (t, degrees or probabilities).
    windows : dict
        {kind of :data:`WINDOW_STYLES`: (legend text, [(start, end), ...])}.
    outliers : list of float
        Times of the one-sample outliers, s.
    extra : dict
        Further panels' data by name (the wheel angle in degrees).
    """

    elapsed_s: np.ndarray
    truth: np.ndarray | None
    series: dict[str, np.ndarray]
    windows: dict[str, tuple[str, list[tuple[float, float]]]]
    outliers: list[float]
    extra: dict[str, np.ndarray] = field(default_factory=dict)


def _road_windows(run_dir: str | Path, trace: pd.DataFrame) -> dict[str, tuple[str, list[tuple[float, float]]]]:
    """Straight stretches, noise bursts and braking of a trace holding :data:`MOTION_COLUMNS`."""
    t, step = trace[ELAPSED].to_numpy(), _step_s(trace)
    is_straight, straight_label = straight_mask(run_dir, trace)
    return {"straight": (straight_label, flag_windows(t, is_straight, step)),
            "burst": ("accelerometer noise burst", burst_windows(trace)),
            "braking": ("braking", flag_windows(t, trace[true_column("brake")].to_numpy(dtype=bool), step))}


def mass_figure_data(run_dir: str | Path, truck_id: str, estimators: list[str]) -> FigureData:
    """Data of :func:`mass_figure`: masses in t, the warm-up, the gear shifts and the outliers."""
    masses = [estimate_column(e, "mass_kg") for e in estimators]
    true_mass, shifting = true_column("mass_kg"), true_column("shifting")
    trace = truck_trace(run_dir, truck_id, [true_mass, shifting, ALL_FAULTS, *masses])
    warmup_s = read_experiment(run_dir)["scoring"]["warmup_s"]
    t = trace[ELAPSED].to_numpy()
    windows = {"warmup": ("warm-up (not scored)", [(float(t[0]), float(warmup_s))]),
               "shift": ("gear shift", flag_windows(t, trace[shifting].to_numpy(dtype=bool), _step_s(trace)))}
    return FigureData(t, trace[true_mass].to_numpy(dtype=float) / 1000.0,
                      {c: trace[c].to_numpy(dtype=float) / 1000.0 for c in masses}, windows, outlier_instants(trace))


def mass_figure(run_dir: str | Path, truck_id: str, estimators: list[str], title: str, path: str | Path) -> Path:
    """Mass estimates against the true mass over time (Figs. 6-9), written as PNG to ``path``.

    The run's scoring warm-up is shaded; the y axis spans the true mass and
    the estimates after it (the estimators start from a 20 t prior), and
    its label says when earlier estimates are clipped.
    """
    data = mass_figure_data(run_dir, truck_id, estimators)
    t, truth = data.elapsed_s, data.truth
    fig, ax = plt.subplots(figsize=(10, 4.8), layout="constrained")
    _shade(ax, data, ("warmup", "shift"))
    _mark_outliers(ax, data.outliers)
    ax.plot(t, truth, label="true mass", **TRUTH_STYLE)
    for colour, (column, values) in zip(ESTIMATOR_COLOURS, data.series.items()):
        ax.plot(t, values, color=colour, lw=1.3, label=label(estimate_variant(column)))
    warmup_end = data.windows["warmup"][1][0][1]
    everything = np.concatenate([*data.series.values(), truth])
    scored = np.concatenate([v[t >= warmup_end] for v in data.series.values()] + [truth])
    scored = scored[np.isfinite(scored)]
    low, high = scored.min(), scored.max()
    pad = 0.08 * max(high - low, 0.05 * truth.max())
    ax.set_ylim(low - pad, high + pad)
    clipped = np.nanmin(everything) < low - pad or np.nanmax(everything) > high + pad
    ax.set(xlabel="time since departure [s]", ylabel="mass [t]" + (" (axis clipped)" if clipped else ""),
           title=title, xlim=(t[0], t[-1]))
    ax.grid(alpha=0.3)
    _legend_outside(ax)
    return _save(fig, path)


def slope_figure_data(run_dir: str | Path, truck_id: str, variants: list[str]) -> FigureData:
    """Data of :func:`slope_figure`: slopes and the wheel angle in degrees, the road's windows, the outliers."""
    slopes = [estimate_column(v, "slope_rad") for v in variants]
    steering = true_column("steering_angle_rad")
    trace = truck_trace(run_dir, truck_id, [*MOTION_COLUMNS, steering, *slopes])
    return FigureData(trace[ELAPSED].to_numpy(), np.degrees(trace[true_column("slope_rad")].to_numpy(dtype=float)),
                      {c: np.degrees(trace[c].to_numpy(dtype=float)) for c in slopes},
                      _road_windows(run_dir, trace), outlier_instants(trace),
                      {"wheel_angle_deg": np.degrees(trace[steering].to_numpy(dtype=float))})


def slope_figure(run_dir: str | Path, truck_id: str, panels: list[tuple[str, list[str]]], title: str,
                 path: str | Path) -> Path:
    """Slope estimates against the true slope, one panel per (heading, variants), and the steering angle.

    Figs. 11, 13 and 15 of the paper (its Figs. 10, 12 and 14, the wheel
    angle, are the bottom panel), written as PNG to ``path``.
    """
    data = slope_figure_data(run_dir, truck_id, [v for _heading, names in panels for v in names])
    t = data.elapsed_s
    fig, axes = plt.subplots(len(panels) + 1, 1, figsize=(11, 3.3 * len(panels) + 2.2), sharex=True,
                             height_ratios=[3] * len(panels) + [1.4], layout="constrained")
    for ax, (heading, names) in zip(axes, panels):
        _shade(ax, data, ("straight", "burst"))
        _mark_outliers(ax, data.outliers)
        ax.plot(t, data.truth, label="true slope", **TRUTH_STYLE)
        for colour, name in zip(ESTIMATOR_COLOURS, names):
            ax.plot(t, data.series[estimate_column(name, "slope_rad")], color=colour, lw=1.0, ls=line_style(name),
                    label=label(name))
        ax.set(ylabel="slope [deg]", title=heading)
        ax.grid(alpha=0.3)
        _legend_outside(ax)
    steer = axes[-1]
    _shade(steer, data, ("straight",), legend=False)
    steer.plot(t, data.extra["wheel_angle_deg"], color="tab:gray", lw=1.0)
    steer.set(xlabel="time since departure [s]", ylabel="wheel angle δ [deg]", xlim=(t[0], t[-1]))
    steer.grid(alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def mode_figure_data(run_dir: str | Path, truck_id: str, variants: list[str]) -> FigureData:
    """Data of :func:`mode_figure`: μ_kinematic and μ_dynamic of each variant, the road's windows, the outliers."""
    columns = [estimate_column(v, p) for v in variants for p in ("p_kinematic", "p_dynamic")]
    trace = truck_trace(run_dir, truck_id, MOTION_COLUMNS + columns)
    return FigureData(trace[ELAPSED].to_numpy(), None, {c: trace[c].to_numpy(dtype=float) for c in columns},
                      _road_windows(run_dir, trace), outlier_instants(trace))


def mode_figure(run_dir: str | Path, truck_id: str, variants: list[str], title: str, path: str | Path) -> Path:
    """IMM mode probabilities over time, one panel per IMM variant (Fig. 16), written as PNG to ``path``."""
    data = mode_figure_data(run_dir, truck_id, variants)
    t = data.elapsed_s
    fig, axes = plt.subplots(len(variants), 1, figsize=(11, 3.2 * len(variants)), sharex=True, squeeze=False,
                             layout="constrained")
    for ax, name in zip(axes[:, 0], variants):
        _shade(ax, data, ("straight", "burst", "braking"))
        _mark_outliers(ax, data.outliers)
        ax.plot(t, data.series[estimate_column(name, "p_kinematic")], color="tab:blue", lw=1.2, label="kinematic model")
        ax.plot(t, data.series[estimate_column(name, "p_dynamic")], color="tab:orange", lw=1.2, label="dynamic model")
        ax.set(ylabel="model probability", ylim=(-0.02, 1.02), title=label(name))
        ax.grid(alpha=0.3)
        _legend_outside(ax)
    axes[-1, 0].set(xlabel="time since departure [s]", xlim=(t[0], t[-1]))
    fig.suptitle(title)
    return _save(fig, path)
