"""Vahidi, Stefanopoulou & Peng (2005): RLS with multiple forgetting of mass and grade, batched over slots.

Why not Vahidi et al.'s decoupled scalar gains
L_i = P_i u_i / (λ_i + u_i² P_i) (which drop the cross-covariance P₁₂):
they are exact only when u₁ and u₂ are uncorrelated, and here u₂ is a
constant while u₁ ≈ m g (f + sin β) has a large mean -- the two columns
are nearly collinear whenever the truck cruises.  The decoupled law then
counts every sample of u₁ as information on 1/m, so P₁ collapses long
before the mass is identified and m̂ stalls (docs/findings/mass_rls.md).
Keeping P₁₂ makes the same law an exact least-squares solution; with
Λ = λI it is plain RLS.
"""

from __future__ import annotations

import math

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from estimators.base import GRAVITY, TORQUE_BALANCE_SIGNALS, Estimator, all_finite, require
from estimators.features import FrameFeatures, remember_wheel_speed
from estimators.frame import Frame
from estimators.kernels import step_alone
from estimators.mass.supervision import (MassSupervision, validate_forgetting, validate_regression,
                                         validated_mass_bounds)


class RLSMultipleForgetting(Estimator):
    """Vahidi, Stefanopoulou & Peng (2005): RLS with multiple forgetting, mass and grade jointly.

    The longitudinal balance divided by m,
    :math:`\\dot v_x + g f = \\theta_1 (F_t - F_{aero}) - g\\,\\theta_2` with
    θ₁ = 1/m, θ₂ = sin β, is written y = uᵀθ with y = v̇_x + g f,
    u = [F_t − F_aero, −g].  Each parameter has its own forgetting factor
    (mass slow, grade fast).  The update is least squares on the full 2×2
    covariance with per-parameter ("vector") forgetting Λ = diag(λ₁, λ₂):

    .. math::

        e = y - u^T\\theta, \\quad L = \\frac{P u}{1 + u^T P u}, \\quad
        \\theta \\mathrel{+}= L e, \\quad
        P = \\Lambda^{-1/2} (P - L u^T P) \\Lambda^{-1/2} .

    Why the full covariance instead of Vahidi et al.'s decoupled scalar
    gains: see the module docstring.

    Parameter projection (a standard safeguard of adaptive laws): θ₁ is kept
    in [1/max, 1/min] of ``mass_bounds_kg`` (1/m near zero would otherwise
    map a small error of θ₁ to an unbounded mass), and θ₂ in
    [−sin β_max, sin β_max] of ``slope_bound_rad`` (a wheel-speed outlier
    differentiated at 10 Hz would otherwise drive sin β past ±1, where arcsin
    and the variance below have no value).

    v̇_x is the backward difference of consecutive wheel speeds (this baseline
    does not use the accelerometer, as in Vahidi et al.).  Variances by the
    delta method: Var m ≈ σ² P₁₁ / θ₁⁴, Var β ≈ σ² P₂₂ / (1 − θ₂²).

    Parameters
    ----------
    forgetting_mass, forgetting_grade : float
        λ₁ and λ₂, 0.9 < λ <= 1.
    residual_std : float
        Residual standard deviation σ, m/s² (differentiated 10 Hz wheel speed).
    initial_mass_kg, initial_mass_std_kg : float
        Prior mass and its standard deviation, kg.
    initial_grade_std : float
        Prior standard deviation of sin β.
    mass_bounds_kg : (float, float)
        Physical range the mass estimate is projected onto, kg.
    slope_bound_rad : float
        β_max, rad, 0 < β_max < π/2: the grade estimate is projected onto |β| ≤ β_max
        (0.35 rad = 20°, a 36 % grade, steeper than any road a truck drives).
    min_speed_mps, gate_brake, gate_shifting
        Supervisory gating (no excitation gate: the grade must keep tracking).

    Attributes
    ----------
    theta1_, theta2_ : ndarray (N,)
        1/m and sin β.
    P00_, P01_, P11_ : ndarray (N,)
        Their RLS covariance for unit residual variance.
    prev_speed_ : ndarray (N,)
        Previous wheel speed (NaN after a reset or a missing reading).
    """

    quantity = "mass+slope"
    requires: ClassVar[Mapping[str, tuple[str, ...]]] = {"mass": TORQUE_BALANCE_SIGNALS,
                                                             "slope": TORQUE_BALANCE_SIGNALS}
    outputs = ("mass_kg", "mass_var_kg2", "slope_rad", "slope_var_rad2", "updated", "gated")

    def __init__(self, forgetting_mass: float = 0.9995, forgetting_grade: float = 0.95, residual_std: float = 0.3,
                 initial_mass_kg: float = 15000.0, initial_mass_std_kg: float = 10000.0,
                 initial_grade_std: float = 0.05, mass_bounds_kg=(2000.0, 80000.0), slope_bound_rad: float = 0.35,
                 min_speed_mps: float = 3.0, gate_brake: bool = True, gate_shifting: bool = True):
        owner = type(self).__name__
        validate_regression(owner, forgetting=forgetting_mass, residual_std=residual_std,
                            initial_mass_kg=initial_mass_kg, initial_mass_std_kg=initial_mass_std_kg,
                            min_speed_mps=min_speed_mps, min_excitation_mps2=0.0, forgetting_name="forgetting_mass")
        validate_forgetting(owner, "forgetting_grade", forgetting_grade)
        require(initial_grade_std > 0, owner, "initial_grade_std", initial_grade_std, "a positive number")
        require(0 < slope_bound_rad < math.pi / 2, owner, "slope_bound_rad", slope_bound_rad, "0 < β_max < π/2")
        bounds = validated_mass_bounds(owner, mass_bounds_kg, initial_mass_kg)
        self.forgetting_mass = forgetting_mass
        self.forgetting_grade = forgetting_grade
        self.residual_std = residual_std
        self.initial_mass_kg = initial_mass_kg
        self.initial_mass_std_kg = initial_mass_std_kg
        self.initial_grade_std = initial_grade_std
        self.mass_bounds_kg = bounds
        self.slope_bound_rad = slope_bound_rad
        self.min_speed_mps = min_speed_mps
        self.gate_brake = gate_brake
        self.gate_shifting = gate_shifting
        self.supervision_ = MassSupervision(min_speed_mps=min_speed_mps, min_excitation_mps2=0.0,
                                            gate_brake=gate_brake, gate_shifting=gate_shifting)

    def _allocate(self, n_slots: int) -> None:
        for name in ("theta1_", "theta2_", "P00_", "P01_", "P11_", "prev_speed_"):
            setattr(self, name, np.empty(n_slots))

    def reset(self, slots: np.ndarray) -> None:
        m0 = self.initial_mass_kg
        self.theta1_[slots] = 1.0 / m0
        self.theta2_[slots] = 0.0
        # std of 1/m by the delta method: σ_m / m²
        self.P00_[slots] = (self.initial_mass_std_kg / m0**2 / self.residual_std) ** 2
        self.P01_[slots] = 0.0
        self.P11_[slots] = (self.initial_grade_std / self.residual_std) ** 2
        self.prev_speed_[slots] = np.nan

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        compiled = step_alone(self, frame, mass_kg, features)
        if compiled is not None:
            return compiled
        if features is None:
            features = FrameFeatures(frame, self.vehicle_, self.prev_speed_)
        y = features.speed_rate_mps2 + features.rolling_accel_mps2
        u1 = features.regression_force_N
        u2 = -GRAVITY
        present = frame.active & all_finite(y, u1)
        lam1, lam2 = self.forgetting_mass, self.forgetting_grade
        P00, P01, P11 = self.P00_, self.P01_, self.P11_
        with np.errstate(invalid="ignore", over="ignore"):   # NaN inputs of absent slots: masked out below
            accept = present & self.supervision_.accept(features, u1)
            e = y - u1 * self.theta1_ - u2 * self.theta2_
            Pu0 = P00 * u1 + P01 * u2
            Pu1 = P01 * u1 + P11 * u2
            den = 1.0 + u1 * Pu0 + u2 * Pu1
            lo, hi = self.mass_bounds_kg
            theta1 = np.clip(self.theta1_ + Pu0 / den * e, 1.0 / hi, 1.0 / lo)
            sin_bound = math.sin(self.slope_bound_rad)
            theta2 = np.clip(self.theta2_ + Pu1 / den * e, -sin_bound, sin_bound)
            new_P00 = (P00 - Pu0 * Pu0 / den) / lam1
            new_P01 = (P01 - Pu0 * Pu1 / den) / np.sqrt(lam1 * lam2)
            new_P11 = (P11 - Pu1 * Pu1 / den) / lam2
        for state, value in ((self.theta1_, theta1), (self.theta2_, theta2), (P00, new_P00), (P01, new_P01),
                             (P11, new_P11)):
            np.copyto(state, value, where=accept)
        remember_wheel_speed(self.prev_speed_, frame)
        var = self.residual_std**2
        return {
            "mass_kg": 1.0 / self.theta1_,
            "mass_var_kg2": var * P00 / self.theta1_**4,
            "slope_rad": np.arcsin(self.theta2_),
            "slope_var_rad2": var * P11 / (1.0 - self.theta2_**2),
            "updated": accept,
            "gated": present & ~accept,
        }
