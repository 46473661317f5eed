"""The joint mass-slope-offset extended Kalman filter, batched over slots.

State x = [v, β, b, θ] (:mod:`estimators.joint.law`: speed, slope,
accelerometer offset, θ = m_ref/m), covariance P (4×4).  One step:

1. **Predict** with the step's law: x⁻ = [v + Δt α(x), β, b, θ],
   P⁻ = F P Fᵀ + Q, F = I + Δt e₀ (∂α/∂x)ᵀ, Q = diag(q)·Δt (+ (Δt σ_in)² on v
   where the accelerometer is the input).
2. **Update** sequentially with scalar measurements (R diagonal, so this is
   the joint update, each row linearised at the current estimate):
   the wheel speed z_v = v, then, where the force balance holds and an
   accelerometer reads, z_a = h_a(x) = α − v_y r_z + g sin β + b.  For each,
   S = H P Hᵀ + R, K = P Hᵀ / S, x += K ν, P −= K S Kᵀ, accepted when
   ν²/S ≤ the gate bound.
3. **Guards**: a rejected wheel speed re-anchors v on it (v = z_v,
   Var v = R_v, uncorrelated: an outlier of the torque input moved the
   prediction); the blind law does so every step.  θ is projected onto the
   mass bounds.

Why it sees what the single filters do not (Lingman & Schmidtbauer 2002;
Sahlholm 2011 ch. 5; Kidambi et al. 2014): the accelerometer reads
v̇ + g sin β + b and the torque balance gives v̇ = θ'F − g(f + sin β) − …,
so their sum a_sen + g f = θ'F + b (+ inertia and turning terms) is the
mass regression with the offset as intercept, while the wheel speed ties v̇
and hence β.  The offset is observable where the force varies, the mass
where it varies with an accelerometer, or, without one, where the slope
changes slower than the force (shifts, throttle).  A torque gain error
enters the mass 1:1 (:mod:`estimators.joint.calibration` learns it over trips).

Reported estimates are NaN where no information supports them: a
quantity whose posterior standard deviation exceeds ``support_ratio`` times
its prior one (never updated, or the support has decayed), and the offset
of a slot without an accelerometer; ``mass_withheld``, ``slope_withheld``
and ``offset_withheld`` flag those steps.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from estimators.base import TORQUE_BALANCE_SIGNALS, Estimator, require, require_pair
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.kernels import step_alone
from estimators.joint.law import BETA, MASS_SCALE_KG, OFFSET, THETA, V, JointLaw, Mode
from estimators.mass.supervision import validated_mass_bounds

#: Default spectral densities of [v, β, b, θ]: m²/s³, rad²/s, m²/s⁵, 1/s.
DEFAULT_PROCESS_NOISE = (1e-2, 1e-4, 1e-8, 1e-9)
#: Default R of the wheel speed (m²/s², the tuned slope filters' σ² = σ_v² + ρ²/12) and of the accelerometer (m²/s⁴).
DEFAULT_MEASUREMENT_NOISE = (0.000408333, 0.0016)
#: Default NIS bounds of the two scalar updates: the 99.9 % quantile of χ²₁.
DEFAULT_GATE = (10.83, 10.83)


def _outer_update(P: np.ndarray, PH: np.ndarray, S: np.ndarray, where: np.ndarray) -> None:
    """P −= PH PHᵀ / S in the slots ``where`` (in place; PH (4, N), S (N,))."""
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = PH[:, None, :] * PH[None, :, :] / S
    np.subtract(P, delta, out=P, where=where)


class JointEKF(Estimator):
    """Mass, slope and accelerometer offset from one EKF on the torque balance and the accelerometer.

    Parameters
    ----------
    process_noise : 4 floats
        Spectral densities q of [v, β, b, θ]: m²/s³, rad²/s, m²/s⁵, 1/s (θ = 10 t / m).
    measurement_noise : (float, float)
        R of the wheel speed (m²/s²) and of the accelerometer (m²/s⁴).
    gate : (float, float)
        Upper NIS bounds of the wheel-speed and the accelerometer update.
    accel_input_std : float
        Noise of the accelerometer as the input of the kinematic law, m/s².
    initial_mass_kg, initial_mass_std_kg : float
        Prior of the mass of a new trip, kg (its θ prior: m_ref/m₀, m_ref σ_m/m₀²).
    initial_slope_std_rad, initial_offset_std_mps2 : float
        Prior standard deviations of β (rad) and b (m/s²).
    mass_bounds_kg : (float, float)
        Range θ is projected onto, kg.
    support_ratio : float
        An estimate is reported (not NaN) while its posterior std is at most this times its prior std.

    Attributes
    ----------
    x_ : ndarray (4, N)
        Rows v, β, b, θ (v NaN until the first wheel speed).
    P_ : ndarray (4, 4, N)
        Covariance.
    """

    quantity = "mass+slope"
    requires: ClassVar[Mapping[str, tuple[str, ...]]] = {"mass": TORQUE_BALANCE_SIGNALS,
                                                             "slope": TORQUE_BALANCE_SIGNALS}
    outputs = ("mass_kg", "mass_var_kg2", "slope_rad", "slope_var_rad2", "offset_mps2", "offset_var_m2ps4",
               "updated", "gated", "lateral_assumed", "mass_withheld", "slope_withheld", "offset_withheld")

    def __init__(self, process_noise=DEFAULT_PROCESS_NOISE, measurement_noise=DEFAULT_MEASUREMENT_NOISE,
                 gate=DEFAULT_GATE, accel_input_std: float = 0.05, initial_mass_kg: float = 12000.0,
                 initial_mass_std_kg: float = 8000.0, initial_slope_std_rad: float = 0.05,
                 initial_offset_std_mps2: float = 0.1, mass_bounds_kg=(2000.0, 80000.0),
                 support_ratio: float = 0.5):
        owner = type(self).__name__
        q = tuple(float(x) for x in process_noise) if np.ndim(process_noise) == 1 else ()
        require(len(q) == 4 and all(np.isfinite(q)) and all(x >= 0 for x in q), owner, "process_noise",
                process_noise, "four non-negative spectral densities for [v, β, b, θ]")
        self.process_noise = q
        self.measurement_noise = require_pair(owner, "measurement_noise", measurement_noise)
        self.gate = require_pair(owner, "gate", gate)
        for name, value in (("accel_input_std", accel_input_std), ("initial_mass_std_kg", initial_mass_std_kg),
                            ("initial_slope_std_rad", initial_slope_std_rad),
                            ("initial_offset_std_mps2", initial_offset_std_mps2)):
            require(value > 0, owner, name, value, "a positive number")
        require(initial_mass_kg > 0, owner, "initial_mass_kg", initial_mass_kg, "a positive mass")
        require(0 < support_ratio <= 1, owner, "support_ratio", support_ratio, "0 < ratio <= 1")
        self.accel_input_std = accel_input_std
        self.initial_mass_kg = initial_mass_kg
        self.initial_mass_std_kg = initial_mass_std_kg
        self.initial_slope_std_rad = initial_slope_std_rad
        self.initial_offset_std_mps2 = initial_offset_std_mps2
        self.mass_bounds_kg = validated_mass_bounds(owner, mass_bounds_kg, initial_mass_kg)
        self.support_ratio = support_ratio

    @property
    def prior_mean(self) -> np.ndarray:
        """[v, β, b, θ] of a new slot (v NaN until the first wheel speed)."""
        return np.array([np.nan, 0.0, 0.0, MASS_SCALE_KG / self.initial_mass_kg])

    @property
    def prior_std(self) -> np.ndarray:
        """Prior standard deviations of [v, β, b, θ] (v: the wheel-speed noise)."""
        theta_std = MASS_SCALE_KG * self.initial_mass_std_kg / self.initial_mass_kg**2
        return np.array([np.sqrt(self.measurement_noise[0]), self.initial_slope_std_rad,
                         self.initial_offset_std_mps2, theta_std])

    def _allocate(self, n_slots: int) -> None:
        self.x_ = np.empty((4, n_slots))
        self.P_ = np.empty((4, 4, n_slots))

    def reset(self, slots: np.ndarray) -> None:
        self.x_[:, slots] = self.prior_mean[:, None]
        self.P_[:, :, slots] = np.diag(self.prior_std**2)[:, :, None]

    def _predict(self, law: JointLaw, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """x⁻, P⁻ of every slot (module docstring, step 1)."""
        alpha, grad = law.acceleration(self.x_)
        x = self.x_.copy()
        x[V] += dt * alpha
        j = dt * grad
        w = np.einsum("i...,ij...->j...", j, self.P_)          # jᵀP, (4, N)
        P = self.P_.copy()
        P[V] += w
        P[:, V] += w
        P[V, V] += np.einsum("i...,i...->...", w, j)
        q = np.asarray(self.process_noise) * dt
        P[np.arange(4), np.arange(4)] += q[:, None]
        P[V, V] += np.where(law.mode == Mode.KINEMATIC, (dt * self.accel_input_std) ** 2, 0.0)
        return x, P

    def _scalar_update(self, x: np.ndarray, P: np.ndarray, H: np.ndarray, nu: np.ndarray, R: float,
                       bound: float, present: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Apply one scalar measurement in place where ``present`` and its NIS ≤ ``bound``; (accepted, rejected)."""
        PH = np.einsum("ij...,j...->i...", P, H)
        S = np.einsum("i...,i...->...", H, PH) + R
        with np.errstate(invalid="ignore", divide="ignore"):
            accept = present & (nu * nu <= bound * S)
            np.add(x, PH * (nu / S), out=x, where=accept)
        _outer_update(P, PH, S, accept)
        return accept, present & ~accept

    def _anchor_speed(self, x: np.ndarray, P: np.ndarray, speed: np.ndarray, where: np.ndarray) -> None:
        """v = z_v with Var v = R_v, uncorrelated with the rest, in the slots ``where``."""
        np.copyto(x[V], speed, where=where)
        P[V, :, where] = 0.0
        P[:, V, where] = 0.0
        P[V, V, where] = self.measurement_noise[0]

    def _law(self, features: FrameFeatures) -> JointLaw:
        """The step's law of every slot (:meth:`JointLaw.from_features`)."""
        return JointLaw.from_features(features)

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        compiled = step_alone(self, frame, mass_kg, features)
        if compiled is not None:
            return compiled
        features = FrameFeatures(frame, self.vehicle_) if features is None else features
        law = self._law(features)
        speed = frame.wheel_speed_mps
        seen = frame.active & np.isfinite(speed)
        fresh = seen & np.isnan(self.x_[V])
        self._anchor_speed(self.x_, self.P_, speed, fresh)
        running = seen & ~fresh
        with np.errstate(invalid="ignore", over="ignore"):
            x, P = self._predict(law, frame.dt_s)
            H = np.zeros_like(x)
            H[V] = 1.0
            filtered = running & (law.mode != Mode.BLIND)
            speed_ok, speed_rejected = self._scalar_update(x, P, H, speed - x[V], self.measurement_noise[0],
                                                           self.gate[0], filtered)
            self._anchor_speed(x, P, speed, speed_rejected | (running & (law.mode == Mode.BLIND)))
            h, H = law.specific_force(x)
            accel_present = filtered & law.balance & np.isfinite(law.accel)
            accel_ok, accel_rejected = self._scalar_update(x, P, H, law.accel - h, self.measurement_noise[1],
                                                           self.gate[1], accel_present)
            lo, hi = MASS_SCALE_KG / np.array(self.mass_bounds_kg)[::-1]
            np.clip(x[THETA], lo, hi, out=x[THETA])
        np.copyto(self.x_, x, where=running)
        np.copyto(self.P_, P, where=running)
        return self._outputs(speed_ok | accel_ok, speed_rejected | accel_rejected, filtered & law.lateral_assumed)

    def _outputs(self, updated: np.ndarray, gated: np.ndarray, assumed: np.ndarray) -> dict[str, np.ndarray]:
        """The reported estimates, NaN where unsupported (module docstring), and the ``<quantity>_withheld`` flags.

        A flag is set where the posterior variance exceeds its limit; a NaN variance (which no step should
        produce) reports NaN with the flag clear.
        """
        var = self.P_[np.arange(4), np.arange(4)]
        limit = (self.support_ratio * self.prior_std) ** 2
        theta = self.x_[THETA]
        mass = MASS_SCALE_KG / theta
        nan = np.nan
        return {
            "mass_kg": np.where(var[THETA] <= limit[THETA], mass, nan),
            "mass_var_kg2": np.where(var[THETA] <= limit[THETA], var[THETA] * (mass / theta) ** 2, nan),
            "slope_rad": np.where(var[BETA] <= limit[BETA], self.x_[BETA], nan),
            "slope_var_rad2": np.where(var[BETA] <= limit[BETA], var[BETA], nan),
            "offset_mps2": np.where(var[OFFSET] <= limit[OFFSET], self.x_[OFFSET], nan),
            "offset_var_m2ps4": np.where(var[OFFSET] <= limit[OFFSET], var[OFFSET], nan),
            "updated": updated,
            "gated": gated,
            "lateral_assumed": assumed,
            "mass_withheld": var[THETA] > limit[THETA],
            "slope_withheld": var[BETA] > limit[BETA],
            "offset_withheld": var[OFFSET] > limit[OFFSET],
        }
