r"""The process and measurement laws of the joint mass-slope-offset state, for one step of all slots.

State x = [v, β, b, θ]: speed v (m/s), slope β (rad), accelerometer offset
b (m/s²) and the scaled inverse mass θ = m_ref / m (dimensionless,
m_ref = :data:`MASS_SCALE_KG`; the torque balance is linear in 1/m, and the
scaling keeps the covariance well conditioned).  Per slot and step one of
four laws holds (:class:`Mode`):

* **dynamic** -- traction known (no brake, no shift, torque and gear finite):
  the body-frame balance of :mod:`estimators.vehicle_dynamics` divided by the
  equivalent mass m + m_rot(i_g),

  .. math::

      \alpha = \rho\,[\theta' (F_t - k v|v|) + v_y r_z - F_c/m - g (f\cos\beta + \sin\beta)],
      \quad \theta' = \theta / m_{ref}, \quad \rho = \frac{1}{1 + m_{rot}\theta'} ;

* **shift** -- a gear shift interrupts traction: the same law with F_t = 0
  and the engine decoupled (m_rot of the wheels alone), known without torque;
* **kinematic** -- braking (the brake force is not measured) or torque
  missing, with an accelerometer: α = (a_sen − b + v_y r_z − g sin β)/(1 + κ),
  the accelerometer an input, not a measurement;
* **blind** -- neither: nothing predicts v (it is re-anchored on the wheel speed).

v_{k+1} = v_k + Δt α; β, b and θ are random walks.  The accelerometer,
measured in the dynamic and shift laws, reads

.. math::

    h_a = (1 + \kappa)\,\alpha - v_y r_z + g \sin\beta + b, \qquad \kappa = g k_p,

the specific force plus the offset (bias and mounting misalignment g θ_m)
plus the chassis pitch k_p v̇ that tilts the sensor axis under acceleration
(the first-order terms of a·cos ϑ + g cos β sin ϑ, ϑ = θ_m + k_p v̇).

Assumptions: v_y r_z and F_c/m come from the steady-state single-track
model of :class:`estimators.features.FrameFeatures`; where the yaw rate,
steering angle or lateral constants are missing they are taken as zero
(a straight road) and the slot is flagged (:attr:`JointLaw.lateral_assumed`).
Missing rotating inertias count as m_rot = 0, a missing pitch stiffness as k_p = 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from estimators.features import FrameFeatures
from estimators.vehicle_dynamics import GRAVITY, rotating_mass

#: m_ref of the state θ = m_ref / m, kg.
MASS_SCALE_KG = 10_000.0
#: State rows.
V, BETA, OFFSET, THETA = range(4)


class Mode(IntEnum):
    """Which law holds for a slot at a step (module docstring)."""

    BLIND = 0
    KINEMATIC = 1
    SHIFT = 2
    DYNAMIC = 3


@dataclass
class JointLaw:
    """One step's inputs of every slot, arrays (N,).

    Attributes
    ----------
    mode : ndarray of int
        :class:`Mode` per slot.
    force_N : ndarray
        F_t (0 in the shift law), N.
    rotating_mass_kg : ndarray
        m_rot of the engaged (or, shifting, decoupled) driveline, kg.
    aero : ndarray
        k = ½ρC_dA, N·s²/m².
    rolling : ndarray
        f.
    yaw_coupling, cornering : ndarray
        v_y r_z and F_c/m, m/s² (0 where assumed).
    accel : ndarray
        a_sen, m/s² (NaN without an accelerometer).
    pitch : ndarray
        κ = g k_p, the accelerometer's extra reading per unit v̇.
    lateral_assumed : ndarray of bool
        The lateral terms were taken as zero for want of yaw rate, steering or constants.
    """

    mode: np.ndarray
    force_N: np.ndarray
    rotating_mass_kg: np.ndarray
    aero: np.ndarray
    rolling: np.ndarray
    yaw_coupling: np.ndarray
    cornering: np.ndarray
    accel: np.ndarray
    pitch: np.ndarray
    lateral_assumed: np.ndarray

    @classmethod
    def from_features(cls, features: FrameFeatures) -> JointLaw:
        """The law of every slot from the frame's shared features and the vehicle constants."""
        frame, veh = features.frame, features.vehicle
        shifting, braking = frame.shifting, frame.brake
        force = features.traction_force_N
        traction = ~braking & ~shifting & np.isfinite(force)
        accel_ok = np.isfinite(frame.accel_long_mps2)
        mode = np.where(traction, Mode.DYNAMIC, np.where(shifting & ~braking, Mode.SHIFT,
                                                         np.where(accel_ok, Mode.KINEMATIC, Mode.BLIND)))
        with np.errstate(invalid="ignore"):
            m_rot = rotating_mass(frame.gear_ratio, veh.final_drive, veh.driveline_efficiency, veh.wheel_radius_m,
                                  veh.engine_inertia_kgm2, veh.gearbox_inertia_kgm2, veh.wheel_inertia_kgm2,
                                  engine_coupled=~shifting)
            wheels_only = veh.wheel_inertia_kgm2 / (veh.wheel_radius_m * veh.wheel_radius_m)
        m_rot = np.where(shifting, wheels_only, m_rot)
        yaw, corner = features.yaw_coupling_mps2, features.cornering_drag_per_mass_mps2
        yaw_known, corner_known = np.isfinite(yaw), np.isfinite(corner)
        return cls(mode=mode.astype(np.int8), force_N=np.where(mode == Mode.DYNAMIC, force, 0.0),
                   rotating_mass_kg=np.nan_to_num(m_rot, nan=0.0), aero=features.aero_coefficient,
                   rolling=veh.rolling_resistance, yaw_coupling=np.where(yaw_known, yaw, 0.0),
                   cornering=np.where(corner_known, corner, 0.0), accel=frame.accel_long_mps2,
                   pitch=GRAVITY * np.nan_to_num(veh.pitch_stiffness_rad_per_mps2, nan=0.0),
                   lateral_assumed=~yaw_known | (~corner_known & (mode >= Mode.SHIFT)))

    @property
    def balance(self) -> np.ndarray:
        """Slots whose speed follows the force balance (dynamic or shift law)."""
        return self.mode >= Mode.SHIFT

    def acceleration(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """α(x) and its gradient ∂α/∂x (4, N) at the states x (4, N); 0 in the blind law."""
        v, beta, _b, theta = x
        sin_b, cos_b = np.sin(beta), np.cos(beta)
        inv_mass = theta / MASS_SCALE_KG
        rho = 1.0 / (1.0 + self.rotating_mass_kg * inv_mass)
        drag = self.aero * v * np.abs(v)
        grade = GRAVITY * (self.rolling * cos_b + sin_b)
        unscaled = inv_mass * (self.force_N - drag) + self.yaw_coupling - self.cornering - grade
        balance_alpha = rho * unscaled
        grad = np.zeros((4, *v.shape))
        kinematic = self.mode == Mode.KINEMATIC
        scale = 1.0 / (1.0 + self.pitch)
        alpha = np.where(kinematic, scale * (self.accel - _b + self.yaw_coupling - GRAVITY * sin_b),
                         np.where(self.balance, balance_alpha, 0.0))
        grad[V] = np.where(self.balance, -2.0 * rho * inv_mass * self.aero * np.abs(v), 0.0)
        grad[BETA] = np.where(self.balance, -rho * GRAVITY * (cos_b - self.rolling * sin_b),
                              np.where(kinematic, -scale * GRAVITY * cos_b, 0.0))
        grad[OFFSET] = np.where(kinematic, -scale, 0.0)
        grad[THETA] = np.where(self.balance, rho * ((self.force_N - drag) - self.rotating_mass_kg * balance_alpha)
                               / MASS_SCALE_KG, 0.0)
        return alpha, grad

    def specific_force(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The accelerometer's prediction h_a(x) = (1 + κ)α − v_y r_z + g sin β + b and its gradient (4, N)."""
        alpha, grad = self.acceleration(x)
        beta = x[BETA]
        grad *= 1.0 + self.pitch
        h = (1.0 + self.pitch) * alpha - self.yaw_coupling + GRAVITY * np.sin(beta) + x[OFFSET]
        grad[BETA] += GRAVITY * np.cos(beta)
        grad[OFFSET] += 1.0
        return h, grad
