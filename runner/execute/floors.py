"""Oracle batch estimates per trip: the floors an online estimator of the same sensors is measured against.

Both see a trip's frames as recorded (the same sensors and faults) and only
the samples the variant itself used (its ``updated`` flag: the same
gating), but the whole trip at once:

* **mass** — least squares of the regression with the offset estimated
  jointly, y_k = m φ_k + c over the used samples k (y the regression force
  F_t − ½ρC_dA v², φ = a_sen + f g, :class:`estimators.features.FrameFeatures`),
  Huber-weighted against the injected outliers (:func:`robust_mass_fit`);
  its error is |m̂ − m| / m in %, one value per trip.
* **slope** — a fixed-interval (Rauch-Tung-Striebel) smoother of the
  kinematic model, state x = [v, s] with s = sin β,

  .. math::

      v_{k+1} = v_k + Δt (a_{sen,k} − g s_k), \\qquad s_{k+1} = s_k,

  process noise Q = diag(q_v, q_s)·Δt with the tuned slope filters'
  spectral densities (:data:`estimators.presets.TUNED_SLOPE`), measurement
  v_w = v + noise of variance R = σ_v² + ρ²/12 of the run's wheel-speed
  sensor, updated only on the samples the variant used; its error is
  asin(ŝ) − β per sample, scored after the warm-up like the summary.

A floor is the fleet mean over trips of the per-trip RMSE (mass in %,
slope in degrees).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from analysis.rundir import true_column
from estimators.features import FrameFeatures
from estimators.frame import Frame, VehicleParams
from estimators.presets import TUNED_SLOPE
from estimators.vehicle_dynamics import GRAVITY
from runner.execute.resynthesis import SynthesizedChunk
from runner.logs.frames import FrameStepper

#: Huber threshold in robust standard deviations, and the reweighting iterations of the mass fit.
HUBER_K, HUBER_ITERATIONS = 1.345, 10
#: Frame signals the floors read.
_SIGNALS = ("engine_torque_Nm", "gear_ratio", "wheel_speed_mps", "accel_long_mps2")


@dataclass
class FloorInputs:
    """Per row of a run: its trip code, time, regression (y, φ), wheel speed, accelerometer, variants' flags.

    Attributes
    ----------
    columns : dict of str to ndarray (R,)
        ``code``, ``t_s``, ``y``, ``phi``, ``wheel_speed_mps``, ``accel_long_mps2``, ``true_slope_rad``,
        ``true_mass_kg`` and one ``<variant>.updated`` flag per variant.
    """

    columns: dict[str, np.ndarray]

    @classmethod
    def of_chunk(cls, codes: np.ndarray, chunk: SynthesizedChunk, stepper: FrameStepper,
                 updated: dict[str, np.ndarray]) -> FloorInputs:
        """The inputs of one synthesized chunk (``stepper``: the FrameStepper that holds each trip's constants)."""
        n = len(codes)
        vehicle = VehicleParams.empty(n)
        for code in np.unique(codes):
            vehicle.assign(codes == code, **stepper.vehicles[int(code)])
        frame = Frame.empty(n, 1.0)
        frame.active[:] = True
        for name in _SIGNALS:
            getattr(frame, name)[:] = chunk.signals[name]
        features = FrameFeatures(frame, vehicle)
        table = chunk.table
        return cls({"code": codes, "t_s": table["t_s"].to_numpy(), "y": features.regression_force_N,
                    "phi": features.excitation_mps2, "wheel_speed_mps": chunk.signals["wheel_speed_mps"],
                    "accel_long_mps2": chunk.signals["accel_long_mps2"],
                    "true_slope_rad": table[true_column("slope_rad")].to_numpy(),
                    "true_mass_kg": table[true_column("mass_kg")].to_numpy(), **updated})

    @classmethod
    def concat(cls, parts: list[FloorInputs]) -> FloorInputs:
        """The rows of every part, in order."""
        return cls({name: np.concatenate([p.columns[name] for p in parts]) for name in parts[0].columns})


def mass_floor_errors(inputs: FloorInputs, flag: str) -> pd.Series:
    """Per trip code: 100·|m̂ − m|/m of the least-squares fit y = m φ + c over the rows where ``flag`` is set.

    NaN for a trip with fewer than two used samples or φ without spread.
    """
    c = inputs.columns
    use = c[flag] & np.isfinite(c["y"]) & np.isfinite(c["phi"])
    frame = pd.DataFrame({"code": c["code"][use], "y": c["y"][use], "phi": c["phi"][use],
                          "m": c["true_mass_kg"][use]})
    errors = {}
    for code, trip in frame.groupby("code", sort=True):
        phi, y = trip["phi"].to_numpy(), trip["y"].to_numpy()
        if len(phi) < 2 or np.ptp(phi) == 0:
            errors[code] = np.nan
            continue
        mass = robust_mass_fit(phi, y)
        errors[code] = 100.0 * abs(mass - trip["m"].iloc[0]) / trip["m"].iloc[0]
    return pd.Series(errors, dtype=float)


def robust_mass_fit(phi: np.ndarray, y: np.ndarray, iterations: int = HUBER_ITERATIONS) -> float:
    """m̂ of y = m φ + c by Huber-weighted least squares (iteratively reweighted).

    Weights w = min(1, k σ̂ / |r|) with k = :data:`HUBER_K` and σ̂ = 1.4826 · median |r − median r|
    of the previous fit's residuals r, starting from the plain least-squares fit; the fault
    outliers a run injects would otherwise dominate the fit, which no online estimator of the
    bench suffers to the same extent.
    """
    design = np.column_stack([phi, np.ones_like(phi)])
    weights = np.ones_like(phi)
    for _ in range(iterations + 1):
        root = np.sqrt(weights)
        theta, *_ = np.linalg.lstsq(design * root[:, None], y * root, rcond=None)
        residual = y - design @ theta
        scale = 1.4826 * np.median(np.abs(residual - np.median(residual)))
        if not scale > 0:
            break
        weights = np.minimum(1.0, HUBER_K * scale / np.maximum(np.abs(residual), 1e-300))
    return float(theta[0])


def _grid(inputs: FloorInputs, step_s: float, names: list[str]) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The rows laid out as (K, n_trips) arrays on each trip's own step grid (NaN / False after its end)."""
    c = inputs.columns
    codes, position = np.unique(c["code"], return_inverse=True)
    start = pd.Series(c["t_s"]).groupby(position).transform("min").to_numpy()
    k = np.rint((c["t_s"] - start) / step_s).astype(np.int64)
    grids = {}
    for name in names:
        values = c[name]
        grid = np.zeros((k.max() + 1, codes.size), dtype=bool) if values.dtype == bool else np.full(
            (k.max() + 1, codes.size), np.nan)
        grid[k, position] = values
        grids[name] = grid
    return grids, codes


def smoothed_slope(accel: np.ndarray, wheel: np.ndarray, use: np.ndarray, step_s: float,
                   wheel_var: float) -> np.ndarray:
    """sin β̂ of the RTS smoother (module docstring) on (K, n) grids of a_sen, v_w and the used-sample mask."""
    q_v, q_s = (q * step_s for q in TUNED_SLOPE["process_noise"])
    n_steps, n = accel.shape
    v, s = np.where(np.isfinite(wheel[0]), wheel[0], 0.0), np.zeros(n)
    p11, p12, p22 = np.ones(n), np.zeros(n), np.full(n, 0.01)
    kept = np.empty((n_steps, 5, n))  # filtered v, s, P11, P12, P22
    b = -GRAVITY * step_s
    for k in range(n_steps):
        if k:  # predict: x ← F x + [Δt a, 0], P ← F P Fᵀ + Q with F = [[1, b], [0, 1]]
            a = np.nan_to_num(accel[k - 1])
            v = v + step_s * a + b * s
            p11, p12 = p11 + 2 * b * p12 + b * b * p22 + q_v, p12 + b * p22
            p22 = p22 + q_s
        z = wheel[k]
        update = use[k] & np.isfinite(z)
        gain_v, gain_s = p11 / (p11 + wheel_var), p12 / (p11 + wheel_var)
        residual = np.where(update, np.nan_to_num(z) - v, 0.0)
        v, s = v + np.where(update, gain_v, 0.0) * residual, s + np.where(update, gain_s, 0.0) * residual
        p11, p12, p22 = (np.where(update, p11 - gain_v * p11, p11), np.where(update, p12 - gain_v * p12, p12),
                         np.where(update, p22 - gain_s * p12, p22))
        kept[k] = v, s, p11, p12, p22
    smooth = np.empty((n_steps, n))
    v_s, s_s = kept[-1, 0], kept[-1, 1]
    smooth[-1] = s_s
    for k in range(n_steps - 2, -1, -1):  # x_k|K = x_k + C (x_k+1|K − x_k+1|k), C = P_k Fᵀ P_k+1|k⁻¹
        v_f, s_f, a11, a12, a22 = kept[k]
        v_p = v_f + step_s * np.nan_to_num(accel[k]) + b * s_f
        m11, m12, m22 = a11 + 2 * b * a12 + b * b * a22 + q_v, a12 + b * a22, a22 + q_s
        det = m11 * m22 - m12 * m12
        f11, f12, f21, f22 = a11 + b * a12, a12, a12 + b * a22, a22  # P_k Fᵀ
        c11, c12 = (f11 * m22 - f12 * m12) / det, (f12 * m11 - f11 * m12) / det
        c21, c22 = (f21 * m22 - f22 * m12) / det, (f22 * m11 - f21 * m12) / det
        dv, ds = v_s - v_p, s_s - s_f
        v_s, s_s = v_f + c11 * dv + c12 * ds, s_f + c21 * dv + c22 * ds
        smooth[k] = s_s
    return smooth


def slope_floor_errors(inputs: FloorInputs, flag: str, step_s: float, wheel_var: float,
                       warmup_s: float) -> pd.Series:
    """Per trip code: RMSE in degrees of the smoothed slope after the warm-up, the rows where ``flag`` is set used."""
    names = ["accel_long_mps2", "wheel_speed_mps", "true_slope_rad", flag]
    grids, codes = _grid(inputs, step_s, names)
    sin_slope = smoothed_slope(grids["accel_long_mps2"], grids["wheel_speed_mps"], grids[flag], step_s, wheel_var)
    error = np.degrees(np.arcsin(np.clip(sin_slope, -1.0, 1.0)) - grids["true_slope_rad"])
    scored = (np.arange(error.shape[0]) * step_s >= warmup_s)[:, None] & np.isfinite(error)
    squares = np.where(scored, error * error, 0.0).sum(axis=0)
    count = scored.sum(axis=0)
    return pd.Series(np.where(count > 0, np.sqrt(squares / np.maximum(count, 1)), np.nan), index=codes)


def fleet_floors(inputs: FloorInputs, wanted: dict[str, list[str]], step_s: float, wheel_var: float,
                 warmup_s: float) -> dict[tuple[str, str], float]:
    """{(variant, quantity): the fleet mean over trips of the floor's per-trip error} (module docstring)."""
    floors = {}
    for variant, quantities in wanted.items():
        flag = f"{variant}.updated"
        if flag not in inputs.columns:
            continue
        for quantity in quantities:
            errors = (mass_floor_errors(inputs, flag) if quantity == "mass"
                      else slope_floor_errors(inputs, flag, step_s, wheel_var, warmup_s))
            finite = errors.to_numpy()[np.isfinite(errors.to_numpy())]
            floors[(variant, quantity)] = float(finite.mean()) if finite.size else np.nan
    return floors
