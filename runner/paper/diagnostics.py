"""Measurements that explain where the bench's paper replication differs from the paper.

Mass (:func:`mass_diagnostics`), per truck, from the recorded sensor frames
and estimates.  The mass regression of every RLS variant is
(:mod:`estimators.mass.rls`)

.. math::

    y_k = \\frac{T_k i_{g,k} i_0 \\eta}{r_e} - \\tfrac12 C_d A \\rho v_k^2, \\qquad
    \\varphi_k = a_{sen,k} + f g, \\qquad
    r_k = y_k - \\varphi_k \\hat m_{k-1}, \\qquad
    \\psi_k = \\min(1, c / |r_k|),

with the sensor readings the estimator saw, the constants it was given
(``trucks.parquet`` ``vehicle.*``) and its own previous estimate
m̂_{k−1}; ψ_k is MFFRLS's Huber weight (c = the variant's ``huber_c``).
On the steps the estimator used (``<variant>.updated``) the table gives
the share with ψ < 1 (residual larger than c: down-weighted), the mean ψ
and the mean |φ|; on the outlier steps the largest ψ.  The accelerometer
offset b is the median of a_sen − (v̇_x − v_y r_z + g sin β) over the
fault-free steps, and a φ-based mass then carries a bias of about
−m b / φ̄ (φ̄ = mean φ of the used steps).  The plant accelerates the
rotating parts too, y = m φ + δ m v̇_x (δ the class's rotating-mass factor),
which the regression does not model: its least-squares estimate over the
used steps U is biased by

.. math::

    \\Delta m_\\delta = \\delta\\, m\\, \\frac{\\sum_U \\dot v_x \\varphi}{\\sum_U \\varphi^2} .

Per estimator it also gives the RMSE and the bias of the scored steps
before the first outlier, the RMSE from it on, and the first time t' at
which the error is within 5 % of the true mass.

Slope (:func:`slope_diagnostics`): the accuracy of every filter per
driving condition of :mod:`analysis.metrics.conditions` (straight / turning,
braking, fault active), pooled over the run's trucks, with the IMM's mean
kinematic-mode probability, and the RMS over each condition of the
kinematic model's error term v_y r_z expressed as a slope,
atan(v_y r_z / g) in degrees (the bias a kinematic filter takes on there).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.metrics.conditions import DrivingConditions, LABEL_COLUMNS, condition_accuracy
from analysis.metrics.registry import sample_value
from analysis.rundir import (
    estimate_column, fault_columns, read_experiment, read_steps, read_trucks, sensor_column,
    step_columns, true_column, vehicle_column,
)
from analysis.metrics.samples import read_scored, scored_mask
from estimators.vehicle_dynamics import GRAVITY, specific_force
from estimators.features import FrameFeatures
from estimators.frame import FLAGS, OPTIONAL_SIGNALS, SIGNALS, VEHICLE_FIELDS, Frame, VehicleParams
from estimators.registry import create

#: Condition families of the slope diagnostics.
SLOPE_FAMILIES = ("motion", "braking", "faults")
#: Truth columns the diagnostics read.
TRUE_MASS, TRUE_INERTIAL_MASS, TRUE_ACCEL, TRUE_SLOPE, TRUE_SPEED, TRUE_LATERAL_VELOCITY, TRUE_YAW_RATE = (
    true_column(name) for name in ("mass_kg", "inertial_mass_kg", "accel_mps2", "slope_rad", "speed_mps",
                                   "lateral_velocity_mps", "yaw_rate_radps"))
#: Step columns the mass diagnostics read besides t_s, truck_id and the estimates.
MASS_COLUMNS = [TRUE_MASS, TRUE_INERTIAL_MASS, TRUE_ACCEL, TRUE_LATERAL_VELOCITY, TRUE_YAW_RATE, TRUE_SLOPE,
                *(sensor_column(s) for s in (*SIGNALS, *FLAGS) if s not in OPTIONAL_SIGNALS)]


def _variant_spec(run_dir: Path, variant: str) -> dict:
    specs = {e["name"]: e for e in read_experiment(run_dir)["estimators"]}
    if variant not in specs:
        raise ValueError(f"{run_dir}: experiment.json: no estimator {variant!r} (has: {', '.join(specs)})")
    return specs[variant]


def regression_signals(steps: pd.DataFrame, trucks: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """y (N) and φ (m/s²) of every step, by the estimators' own :class:`~estimators.features.FrameFeatures`.

    All recorded steps form one frame (one slot per step) with the sensor
    readings the estimators saw and each step's truck constants
    (``trucks.parquet`` ``vehicle.*``); y and φ depend on nothing else.
    """
    constants = trucks.set_index("vehicle_id").loc[steps["truck_id"].astype(str)]
    vehicle = VehicleParams(**{f: constants[vehicle_column(f)].to_numpy(dtype=float) for f in VEHICLE_FIELDS
                               if vehicle_column(f) in constants})
    frame = Frame(t_s=0.0, dt_s=np.nan, active=np.ones(len(steps), bool),
                  **{s: steps[sensor_column(s)].to_numpy(dtype=float) for s in SIGNALS if sensor_column(s) in steps},
                  **{f: steps[sensor_column(f)].to_numpy(dtype=bool) for f in FLAGS})
    features = FrameFeatures(frame, vehicle)
    return features.regression_force_N, features.excitation_mps2


def huber_residuals(run_dir: str | Path, variant: str = "mffrls", columns: tuple[str, ...] = ()) -> pd.DataFrame:
    """Every recorded step of ``variant`` with its residual r_k and Huber weight ψ_k (module docstring).

    Parameters
    ----------
    run_dir : path
    variant : str
        A mass variant of the run (ψ ≡ 1 for one without ``huber_c``).
    columns : tuple of str
        Further step columns to read.

    Returns
    -------
    DataFrame
        The steps (time order per truck) with ``y_N``, ``phi_mps2``,
        ``residual_N`` and ``huber_weight`` (NaN on a truck's first step, which has no m̂_{k−1}).

    Raises
    ------
    ValueError
        ``variant`` is not an estimator of the run.
    """
    run_dir = Path(run_dir)
    spec = _variant_spec(run_dir, variant)
    huber_c = getattr(create(spec["kind"], **spec["params"]), "huber_c", np.inf)
    wanted = ["t_s", "truck_id", *MASS_COLUMNS, *(estimate_column(variant, o) for o in ("mass_kg", "updated", "gated")),
              *fault_columns(step_columns(run_dir)), *columns]
    steps = read_steps(run_dir, list(dict.fromkeys(wanted)))
    steps = steps.sort_values(["truck_id", "t_s"], kind="stable").reset_index(drop=True)
    y, phi = regression_signals(steps, read_trucks(run_dir))
    previous = steps.groupby("truck_id", observed=True)[estimate_column(variant, "mass_kg")].shift(1)
    previous = previous.to_numpy(dtype=float)
    residual = y - phi * previous
    with np.errstate(divide="ignore", invalid="ignore"):
        weight = np.where(np.isfinite(residual), np.minimum(1.0, huber_c / np.abs(residual)), np.nan)
    return steps.assign(y_N=y, phi_mps2=phi, residual_N=residual, huber_weight=weight)


def mass_diagnostics(run_dir: str | Path, estimators: list[str], variant: str = "mffrls") -> pd.DataFrame:
    """Per truck of the run: how ``variant`` used its samples and why the estimates are biased.

    Parameters
    ----------
    run_dir : path
    estimators : list of str
        Mass variants whose RMSE before / from the first outlier is given.
    variant : str
        The variant whose Huber weights are measured.

    Returns
    -------
    DataFrame
        Index truck_id; ``load_kg``, ``used_share`` (used / present samples),
        ``downweighted_share`` (ψ < 1 among the used), ``mean_weight``,
        ``outlier_max_weight``, ``mean_excitation_mps2`` (mean |φ| of the used),
        ``accel_offset_mps2`` (b), ``offset_bias_kg`` (−m b / φ̄),
        ``inertia_bias_kg`` (Δm_rot = Σ m_rot v̇ φ / Σ φ² over the used samples,
        m_rot = true.inertial_mass_kg − true.mass_kg) and per estimator
        ``<e>.rmse_before_outlier_kg``, ``<e>.bias_before_outlier_kg``,
        ``<e>.rmse_from_outlier_kg`` over the scored steps (after the run's
        warm-up) and ``<e>.first_within_5pct_s`` (over all steps; NaN: never).
    """
    run_dir = Path(run_dir)
    mass_of = {e: estimate_column(e, "mass_kg") for e in estimators}
    steps = huber_residuals(run_dir, variant, tuple(mass_of.values()))
    elapsed = steps["t_s"] - steps.groupby("truck_id", observed=True)["t_s"].transform("min")
    within = {e: (elapsed.where((steps[mass_of[e]] - steps[TRUE_MASS]).abs() <= 0.05 * steps[TRUE_MASS])
                  .groupby(steps["truck_id"], observed=True).min()) for e in estimators}
    steps = steps[scored_mask(steps, read_experiment(run_dir)["scoring"]["warmup_s"])]
    faults = fault_columns(list(steps.columns))
    any_fault = steps[faults].to_numpy(dtype=bool).any(axis=1) if faults else np.zeros(len(steps), bool)
    specific = specific_force(steps[TRUE_ACCEL], steps[TRUE_LATERAL_VELOCITY], steps[TRUE_YAW_RATE],
                              steps[TRUE_SLOPE])
    steps = steps.assign(any_fault=any_fault, accel_error=steps[sensor_column("accel_long_mps2")] - specific)
    trucks = read_trucks(run_dir).set_index("vehicle_id")
    rows = {}
    for truck_id, g in steps.groupby("truck_id", observed=True):
        used = g[estimate_column(variant, "updated")].to_numpy(dtype=bool)
        present = used | g[estimate_column(variant, "gated")].to_numpy(dtype=bool)
        weight, phi = g["huber_weight"].to_numpy(), g["phi_mps2"].to_numpy()
        offset = float(np.nanmedian(g.loc[~g["any_fault"], "accel_error"]))
        mean_phi = float(np.mean(phi[used])) if used.any() else np.nan
        outliers = g["any_fault"].to_numpy() & used
        mass, accel = float(g[TRUE_MASS].iloc[0]), g[TRUE_ACCEL].to_numpy(dtype=float)
        rotating = (g[TRUE_INERTIAL_MASS] - g[TRUE_MASS]).to_numpy(dtype=float)
        row = {"load_kg": float(trucks.loc[str(truck_id), "load_kg"]),
               "used_share": used.sum() / max(present.sum(), 1),
               "downweighted_share": float(np.mean(weight[used] < 1.0)) if used.any() else np.nan,
               "mean_weight": float(np.mean(weight[used])) if used.any() else np.nan,
               "outlier_max_weight": float(np.max(weight[outliers])) if outliers.any() else np.nan,
               "mean_excitation_mps2": float(np.mean(np.abs(phi[used]))) if used.any() else np.nan,
               "accel_offset_mps2": offset,
               "offset_bias_kg": -mass * offset / mean_phi,
               "inertia_bias_kg": float(np.sum((rotating * accel * phi)[used]) / np.sum(phi[used] ** 2))}
        first = g.loc[g["any_fault"], "t_s"].min() if g["any_fault"].any() else np.inf
        before = g["t_s"].to_numpy() < first
        for e in estimators:
            error = g[mass_of[e]].to_numpy(dtype=float) - g[TRUE_MASS].to_numpy(dtype=float)
            row[f"{e}.rmse_before_outlier_kg"] = sample_value("rmse", error[before])
            row[f"{e}.bias_before_outlier_kg"] = sample_value("bias", error[before])
            row[f"{e}.rmse_from_outlier_kg"] = sample_value("rmse", error[~before])
            row[f"{e}.first_within_5pct_s"] = float(within[e].get(truck_id, np.nan))
        rows[str(truck_id)] = row
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("truck_id")


def _per_condition_mean_square(values: np.ndarray, labels: pd.DataFrame, table: pd.DataFrame) -> list[float]:
    """Mean of ``values``² (NaN left out) over the samples of each (condition, bin) row of ``table``."""
    squares = {}
    for family in SLOPE_FAMILIES:
        for label in labels[family].cat.categories:
            chosen = values[(labels[family] == label).to_numpy()]
            chosen = chosen[np.isfinite(chosen)]
            squares[(family, str(label))] = float(np.mean(chosen**2)) if chosen.size else np.nan
    return [squares.get((c, b), np.nan) for c, b in zip(table["condition"], table["bin"])]


def slope_diagnostics(run_dir: str | Path, estimators: list[str]) -> pd.DataFrame:
    """Slope accuracy of ``estimators`` per driving condition, pooled over the run's trucks.

    Returns
    -------
    DataFrame
        Rows of :func:`analysis.metrics.conditions.condition_accuracy` for the
        families :data:`SLOPE_FAMILIES`, plus ``kinematic_error_rms_deg``:
        the RMS of atan(v_y r_z / g) over the condition's samples, in degrees,
        and ``speed_rate_noise_var_m2ps4``: the mean square of the error of
        the slope filters' second measurement, the differentiated wheel speed,
        e_k = (v_w,k − v_w,k−1)/Δt − (v_k − v_{k−1})/Δt against the true
        speed v (the quantity the filters' R₂ declares).
    """
    extra = [TRUE_LATERAL_VELOCITY, sensor_column("wheel_speed_mps")]
    scored = read_scored(run_dir, LABEL_COLUMNS + extra, estimators)
    variants = {v: [q for q in qs if q == "slope"] for v, qs in scored.variants.items()}
    steps = scored.steps.sort_values(["truck_id", "t_s"], kind="stable").reset_index(drop=True)
    table = condition_accuracy(steps, variants)
    table = table[table["condition"].isin(SLOPE_FAMILIES)].reset_index(drop=True)
    labels = DrivingConditions().labels(steps)
    term = np.degrees(np.arctan(steps[TRUE_LATERAL_VELOCITY] * steps[TRUE_YAW_RATE] / GRAVITY))
    table["kinematic_error_rms_deg"] = np.sqrt(_per_condition_mean_square(term.to_numpy(), labels, table))
    by_truck = steps.groupby("truck_id", observed=True)
    dt = by_truck["t_s"].diff()
    speed_rate_error = (by_truck[sensor_column("wheel_speed_mps")].diff() - by_truck[TRUE_SPEED].diff()) / dt
    table["speed_rate_noise_var_m2ps4"] = _per_condition_mean_square(speed_rate_error.to_numpy(), labels, table)
    return table
