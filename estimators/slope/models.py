"""The two vehicle models of the slope filters (Liu 2025 §2.2 and §4.1), batched.

State and measurement (the same for both models, so the IMM compares
likelihoods of one measurement vector):

.. math::

    x = [v_x, \\beta], \\qquad z = [v_w, a_x], \\qquad
    a_x = (v_{w,k} - v_{w,k-1}) / \\Delta t .

**Why a_x is the differentiated wheel speed, not the accelerometer.**  The
paper's h₂ is the *modelled* longitudinal acceleration v̇_x (it contains
−g sin β and +v_y r_z).  An accelerometer reads the specific force
a_sen = v̇_x − v_y r_z + g sin β; written as a function of the state, the
dynamic model's specific force (F − F_aero)/m − g f cos β does not contain
β at all, so with the paper's Q = diag(0.95, 1e-4) (a velocity channel that
carries almost no slope information) β would be unobservable.  With
a_x = v̇_x both models observe β through h₂ = v̇_x(β).  The accelerometer is
the kinematic model's *input* instead.

Each model is an acceleration law α(v, β; u) with its partial derivatives;
the filters use

.. math::

    f(x) = [v + \\Delta t\\, \\alpha(v, \\beta),\\ \\beta], \\qquad
    h(x) = [v,\\ \\alpha(v, \\beta)] .

* :class:`KinematicModel` (paper eq. 4, straight roads):
  α = a_sen − g sin β.  It ignores v_y r_z, so in a turn its slope is biased
  by −v_y r_z / g.
* :class:`DynamicModel` (paper eqs. 18-28, turning roads):
  α = (F_t − F_c)/m̂ + v_y r_z + e − ½ρC_dA v|v|/m̂ − g (f cos β + sin β),
  with F_t = T i_g i_0 η / r_e, the mass m̂ of the chosen mass estimator, and
  the steady-state single-track model for the lateral terms (nominal l_f,
  L, cornering coefficient k; l_r = L − l_f):
  v_y = r_z (l_r − v_w² / (k g)) and cornering drag
  F_c / m = v_w r_z (l_r / L) sin δ.  It rests on torque and mass, so torque
  and parameter errors bias it on long straight grades.

  **Drag as v|v|, not v².**  The speed *state* is a filter variable, not the
  wheel speed: while its measurements are rejected it integrates α, and
  with −k v² a state that has drifted below zero is *accelerated* away
  (v' = v − Δt k v² has a finite-time escape for v < 0, and
  F₀₀ = 1 + Δt ∂α/∂v = 1 + 2Δt k|v| > 1 makes P₀₀ grow geometrically).
  Air drag opposes the motion, so the law uses −k v|v| (∂α/∂v = −2k|v|),
  identical to −k v² for every v ≥ 0.

  **Where the dynamic model is undefined** -- brake applied (the brake force
  is not measured), gear shift in progress (traction interrupted, i_g is
  NaN), torque, gear, mass or lateral constants missing, or a mass estimate
  that is not positive (1/m̂ < 0 makes the filter diverge) -- the step uses
  the kinematic law instead (drive = a_sen, no drag, no rolling term, no
  compensator), in the spirit of the paper's own switch to the longitudinal
  model (end of §4.1): an unmeasured brake force is a model error of
  several m/s².  :meth:`DynamicModel.law` reports these slots in
  ``AccelerationLaw.fallback``; the IMM takes them as carrying no
  information about the mode.

**Minimum-model-error compensator (paper §4.2).**  The uncertainty
d = [ΔF_x,fl, ΔF_x,fr, ΔF_y,fl, ΔF_y,fr, ΔF_x,rl, ΔF_x,rr] (forces, N) enters
the state through G = [c/m; 0] and the measurement through M = [0; c/m] with
c = [cos δ, cos δ, −sin δ, −sin δ, 1, 1].  At the previous estimate x̂:

.. math::

    d = (C^T R^{-1} C + \\gamma)^{-1} C^T R^{-1} (z - \\hat z - S), \\quad
    C = M + \\Delta t\\, L_G h, \\quad S = \\Delta t\\, L_f h,

with ẑ = h(x̂), L_G h = (∂h/∂x) G and L_f h = (∂h/∂x)[α, 0]ᵀ.  Since both
rows of C are multiples of cᵀ/m, C = u cᵀ/m with u = [Δt, 1 + Δt α_v], and
Sherman-Morrison gives the scalar acceleration correction e = (c/m)ᵀ d in
closed form,

.. math::

    e = \\frac{s\\, u^T R^{-1} \\Delta}{1 + s\\, u^T R^{-1} u}, \\qquad
    s = \\sum_i \\frac{c_i^2}{\\gamma_i m^2}, \\quad \\Delta = z - \\hat z - S .

e is computed from z_k and x̂_{k−1} before the prediction and acts in both
f and h of step k (the error over the interval k−1 → k; the paper's eq. 28
indexes it d(k−1)).
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence

import numpy as np

from estimators.base import GRAVITY, all_finite, require
from estimators.features import FrameFeatures

#: Paper §5.1 (Liu 2025): diagonal γ of the compensator's minimum-model-error criterion.
PAPER_COMPENSATOR_WEIGHT = (0.5e-2,) * 6


@dataclass
class AccelerationLaw:
    """α(v, β) = drive − k v|v| − g (f cos β + sin β) for one step, arrays (N,).

    The kinematic model is the special case k = 0, f = 0, drive = a_sen.
    ``v`` and ``beta`` may carry leading axes of cubature points and stacked
    filters (see :meth:`stack`).  The grade term is evaluated as one sine,
    f cos β + sin β = √(1 + f²) sin(β + atan f) (an identity), the hot spot
    of the cubature filters.
    """

    drive: np.ndarray
    drag_per_mass: np.ndarray | float
    rolling: np.ndarray | float
    #: Slots where a dynamic model fell back to the kinematic law (None: none did).
    fallback: np.ndarray | None = None

    def __post_init__(self) -> None:
        self._amplitude = GRAVITY * np.sqrt(1.0 + self.rolling * self.rolling)
        self._phase = np.arctan(self.rolling)
        self._no_drag = np.isscalar(self.drag_per_mass) and self.drag_per_mass == 0.0
        self._no_phase = np.isscalar(self.rolling) and self.rolling == 0.0

    @classmethod
    def stack(cls, laws: Sequence[AccelerationLaw]) -> AccelerationLaw:
        """One law over a leading axis of filters, row j from ``laws[j]``; it falls back where any of them does."""
        rows = {name: np.empty((len(laws),) + np.shape(laws[0].drive)) for name in ("drive", "drag_per_mass", "rolling")}
        for name, stacked in rows.items():
            for row, law in zip(stacked, laws):
                row[...] = getattr(law, name)
        fallbacks = [law.fallback for law in laws if law.fallback is not None]
        return cls(**rows, fallback=np.logical_or.reduce(fallbacks) if fallbacks else None)

    def _angle(self, beta: np.ndarray) -> np.ndarray:
        return beta if self._no_phase else beta + self._phase

    def value(self, v: np.ndarray, beta: np.ndarray) -> np.ndarray:
        """α(v, β) (in place on its own temporaries: this is the hot spot of the cubature filters)."""
        grade = np.sin(self._angle(beta))
        grade *= self._amplitude
        if self._no_drag:
            return np.subtract(self.drive, grade, out=grade)
        alpha = v * np.abs(v)
        alpha *= self.drag_per_mass
        np.subtract(self.drive, alpha, out=alpha)
        alpha -= grade
        return alpha

    def speed_partial(self, v: np.ndarray) -> np.ndarray:
        """∂α/∂v = −2 k |v|."""
        return -2.0 * self.drag_per_mass * np.abs(v)

    def partials(self, v: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(∂α/∂v, ∂α/∂β)."""
        return self.speed_partial(v), -self._amplitude * np.cos(self._angle(beta))

    def slope_for(self, v: np.ndarray, accel: np.ndarray, max_slope_rad: float) -> np.ndarray:
        """The slope that makes the law predict ``accel`` at speed ``v``, within ±``max_slope_rad``.

        The inverse of α in β: with A = g√(1 + f²) and φ = atan f,

        .. math::

            \\beta = \\arcsin\\!\\Big(\\frac{\\mathrm{drive} - k v|v| - a}{A}\\Big) - \\varphi,

        the arcsine's argument clipped to [−1, 1] and β to ±``max_slope_rad``
        (a law that no slope reconciles with ``accel`` gives the nearest bound).
        """
        grade = np.clip((self.drive - self.drag_per_mass * v * np.abs(v) - accel) / self._amplitude, -1.0, 1.0)
        return np.clip(np.arcsin(grade) - self._phase, -max_slope_rad, max_slope_rad)


class KinematicModel:
    """Accelerometer-driven model α = a_sen − g sin β (paper eq. 4)."""

    name = "kinematic"
    needs_mass = False

    def law(self, features: FrameFeatures, mass_kg: np.ndarray | None, v_prev: np.ndarray, beta_prev: np.ndarray,
            R: tuple[float, float]) -> tuple[AccelerationLaw, np.ndarray]:
        """The step's acceleration law and the (N,) mask of slots whose inputs are finite."""
        return AccelerationLaw(features.frame.accel_long_mps2, 0.0, 0.0), features.accel_finite


class DynamicModel:
    """Torque-and-mass model with single-track lateral terms and the §4.2 compensator.

    Parameters
    ----------
    compensator_weight : tuple of 6 float or None
        Diagonal γ of the minimum-model-error criterion (paper: 0.5e-2 each);
        None switches the compensator off (e = 0).
    """

    name = "dynamic"
    needs_mass = True

    def __init__(self, compensator_weight: tuple[float, ...] | None):
        self.compensator_weight = compensator_weight
        if compensator_weight is None:
            self._spread_weights = None
        else:
            # Σ c_i²/γ_i = (1/γ₀ + 1/γ₁)cos²δ + (1/γ₂ + 1/γ₃)sin²δ + 1/γ₄ + 1/γ₅ = w₀ + w₁ sin²δ
            ig = 1.0 / np.asarray(compensator_weight)
            self._spread_weights = (ig[0] + ig[1] + ig[4] + ig[5], ig[2] + ig[3] - ig[0] - ig[1])

    def law(self, features: FrameFeatures, mass_kg: np.ndarray | None, v_prev: np.ndarray, beta_prev: np.ndarray,
            R: tuple[float, float]) -> tuple[AccelerationLaw, np.ndarray]:
        """The step's acceleration law (compensated, kinematic where undefined) and the mask of usable slots.

        The mass-free terms (F_t, v_y r_z, F_c/m, ½ρC_dA, sin δ) are the frame's shared features;
        only the division by this filter's mass estimate m̂ is its own.
        """
        frame = features.frame
        drive = (features.traction_force_N / mass_kg + features.yaw_coupling_mps2
                 - features.cornering_drag_per_mass_mps2)
        drag_per_mass = features.aero_coefficient / mass_kg
        rolling = features.vehicle.rolling_resistance
        defined = all_finite(drive, drag_per_mass, rolling) & (mass_kg > 0.0) & features.traction_known
        accel = frame.accel_long_mps2
        law = AccelerationLaw(np.where(defined, drive, accel), np.where(defined, drag_per_mass, 0.0),
                              np.where(defined, rolling, 0.0), ~defined)
        if self._spread_weights is not None:
            # the compensator acts where the dynamic law is defined (its drive array is this law's own)
            correction = self.correction(law, sin_steer=features.sin_steer, mass_kg=mass_kg, v_prev=v_prev,
                                         beta_prev=beta_prev, z_speed=frame.wheel_speed_mps,
                                         z_accel=features.speed_rate_mps2, dt=frame.dt_s, R=R)
            np.add(law.drive, correction, out=law.drive, where=defined)
        return law, defined | features.accel_finite

    def correction(self, law: AccelerationLaw, *, sin_steer: np.ndarray, mass_kg: np.ndarray,
                   v_prev: np.ndarray, beta_prev: np.ndarray, z_speed: np.ndarray, z_accel: np.ndarray,
                   dt: float, R: tuple[float, float]) -> np.ndarray:
        """Compensator acceleration e = (c/m)ᵀ d of the uncompensated ``law`` (closed form, see module docstring)."""
        w0, w1 = self._spread_weights
        s = (w0 + w1 * (sin_steer * sin_steer)) / (mass_kg * mass_kg)
        alpha = law.value(v_prev, beta_prev)
        alpha_v = law.speed_partial(v_prev)
        u1 = 1.0 + dt * alpha_v
        delta0 = z_speed - v_prev - dt * alpha
        delta1 = z_accel - alpha - dt * alpha_v * alpha
        projected = dt * delta0 / R[0] + u1 * delta1 / R[1]
        norm = dt * dt / R[0] + u1 * u1 / R[1]
        return s * projected / (1.0 + s * norm)


def validated_compensator_weight(owner: str, compensator_weight) -> tuple[float, ...] | None:
    """``compensator_weight`` as six positive floats, or None (compensator off); ValueError naming ``owner``."""
    if compensator_weight is None:
        return None
    try:
        weights = tuple(float(w) for w in compensator_weight)
    except (TypeError, ValueError):
        weights = ()
    require(len(weights) == 6 and all(w > 0 for w in weights), owner, "compensator_weight", compensator_weight,
            "six positive numbers (γ diagonal) or None")
    return weights
