"""Map-aided mass estimators: the frame's grade map (``map_grade_rad``, ``map_grade_std_rad``) in the regression.

:class:`MapGradeMFFRLS` — **mass without an accelerometer** (CAN only).  The
balance (the rotating parts m_rot(i_g) from :func:`estimators.vehicle_dynamics.rotating_mass`
where the vehicle's inertias are known, else 0)

.. math::

    y = F_t - \\tfrac12\\rho C_d A v|v| - m_{rot}\\,\\dot v
      = m\\,(\\dot v + g\\sin\\beta_{map} + f g \\cos\\beta_{map}) = m\\,\\varphi

needs the slope, which the map gives (without a map reading the regression
assumes a flat road, β = 0: all a CAN-only truck without a grade source
can do).  v̇ is the differentiated wheel speed (v_k − v_{k−1})/Δt, whose
noise (≈ 0.3 m/s² at 10 Hz) in a regressor would bias m̂ low (errors in
variables).  So both sides go through the same first-order low-pass,

.. math::

    x_{f,k} = a\\,x_{f,k-1} + (1 - a)\\,x_k, \\qquad a = e^{-\\Delta t/\\tau},

from a zero state at the first usable sample after every interruption
(brake, gear shift, missing signal, below ``min_speed_mps``): a linear filter
with the same zero initial state keeps y_f = m φ_f exactly, and the
regressor's noise drops by about √(Δt / 2τ).  The MFFRLS recursion
(:class:`estimators.mass.ffrls.MFFRLS`) then runs on (y_f, φ_f).

:class:`MapOffsetMFFRLS` — **the accelerometer's offset observable against the
map**.  The accelerometer reads a = v̇ − v_y r_z + g sin β + b, so
r = a − v̇ + v_y r_z − g sin β_map measures b (v_y r_z the features' steady-state
yaw coupling, 0 without a yaw rate).  A scalar Kalman filter per slot estimates b (a random walk of
spectral density ``offset_noise``, from N(0, σ_b0²)) with the measurement
variance

.. math::

    R_k = \\frac{2\\sigma_v^2}{\\Delta t^2} + (g\\,\\sigma_{map})^2\\,\\max\\!\\Big(1, \\frac{L_c}{v\\,\\Delta t}\\Big),

the differentiated speed's noise (σ_v² of the wheel speed) plus the map's, inflated by the samples a
map segment of correlation length L_c spans (one map error per segment, not
per sample).  The mass regression of MFFRLS then uses φ = a − b̂ + f g; where
the map is absent b̂ stays 0 and the estimator is MFFRLS.
"""

from __future__ import annotations

import numpy as np

from estimators.base import GRAVITY, all_finite, require
from estimators.features import FrameFeatures, remember_wheel_speed
from estimators.frame import Frame
from estimators.mass.ffrls import MFFRLS
from estimators.vehicle_dynamics import rotating_mass

#: σ² of the wheel speed, its noise and resolution (0.02 m/s, 0.01 m/s: the tuned slope filters' R[0]), m²/s².
WHEEL_SPEED_VAR = 0.000408333


class MapGradeMFFRLS(MFFRLS):
    """MFFRLS on low-passed force and excitation with the map's grade (CAN only; module docstring).

    Parameters
    ----------
    lowpass_time_constant_s : float
        τ of the low-pass applied to both sides, s.
    **kwargs
        As :class:`~estimators.mass.ffrls.MFFRLS`.

    Attributes
    ----------
    force_f_, excitation_f_ : ndarray (N,)
        The low-passed y_f (N) and φ_f (m/s²).
    running_ : ndarray of bool (N,)
        The low-pass is running (no interruption since its restart).
    prev_speed_ : ndarray (N,)
        Previous wheel speed, m/s (for v̇ when stepped on its own).
    """

    def __init__(self, forgetting: float = 0.9995, huber_c: float = 200.0, residual_std: float = 150.0,
                 initial_mass_kg: float = 20000.0, initial_mass_std_kg: float = 10000.0, min_speed_mps: float = 3.0,
                 min_excitation_mps2: float = 0.1, gate_brake: bool = True, gate_shifting: bool = True,
                 require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0),
                 lowpass_time_constant_s: float = 1.0):
        require(lowpass_time_constant_s > 0, type(self).__name__, "lowpass_time_constant_s", lowpass_time_constant_s,
                "a time constant > 0 s")
        self.lowpass_time_constant_s = lowpass_time_constant_s
        super().__init__(forgetting=forgetting, huber_c=huber_c, residual_std=residual_std,
                         initial_mass_kg=initial_mass_kg, initial_mass_std_kg=initial_mass_std_kg,
                         min_speed_mps=min_speed_mps, min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake,
                         gate_shifting=gate_shifting, require_sign_agreement=require_sign_agreement,
                         mass_bounds_kg=mass_bounds_kg)

    def _allocate(self, n_slots: int) -> None:
        super()._allocate(n_slots)
        self.force_f_, self.excitation_f_ = np.empty(n_slots), np.empty(n_slots)
        self.running_ = np.empty(n_slots, dtype=bool)
        self.prev_speed_ = np.empty(n_slots)

    def reset(self, slots: np.ndarray) -> None:
        super().reset(slots)
        self.force_f_[slots] = self.excitation_f_[slots] = 0.0
        self.running_[slots] = False
        self.prev_speed_[slots] = np.nan

    def _balance(self, frame: Frame, features: FrameFeatures) -> tuple[np.ndarray, np.ndarray]:
        """The unfiltered y − m_rot v̇ and φ of the module docstring."""
        veh, speed_rate = self.vehicle_, features.speed_rate_mps2
        m_rot = rotating_mass(frame.gear_ratio, veh.final_drive, veh.driveline_efficiency, veh.wheel_radius_m,
                              veh.engine_inertia_kgm2, veh.gearbox_inertia_kgm2, veh.wheel_inertia_kgm2,
                              ~frame.shifting)
        grade = np.where(np.isfinite(frame.map_grade_rad), frame.map_grade_rad, 0.0)
        force = features.regression_force_N - np.where(np.isfinite(m_rot), m_rot, 0.0) * speed_rate
        return force, speed_rate + GRAVITY * np.sin(grade) + features.rolling_accel_mps2 * np.cos(grade)

    def _signals(self, frame: Frame, features: FrameFeatures | None) -> tuple[np.ndarray, ...]:
        """y_f, φ_f, present (the low-pass ran this step), accept (present and not gated)."""
        if features is None:
            features = FrameFeatures(frame, self.vehicle_, self.prev_speed_)
        with np.errstate(invalid="ignore"):
            force, excitation = self._balance(frame, features)
            usable = (frame.active & all_finite(force, excitation) & ~frame.brake & ~frame.shifting
                      & (frame.wheel_speed_mps >= self.min_speed_mps))
            a = np.exp(-frame.dt_s / self.lowpass_time_constant_s)
            keep = np.where(self.running_, a, 0.0)
            np.copyto(self.force_f_, keep * self.force_f_ + (1.0 - a) * force, where=usable)
            np.copyto(self.excitation_f_, keep * self.excitation_f_ + (1.0 - a) * excitation, where=usable)
            np.copyto(self.running_, usable, where=frame.active)
            accept = usable & self.supervision_.accept(features, self.excitation_f_, self.force_f_)
        remember_wheel_speed(self.prev_speed_, frame)
        return self.force_f_.copy(), self.excitation_f_.copy(), usable, accept


class MapOffsetMFFRLS(MFFRLS):
    """MFFRLS with the accelerometer offset estimated against the grade map (module docstring).

    Parameters
    ----------
    initial_offset_std_mps2 : float
        σ_b0 of a new trip's offset, m/s².
    offset_noise : float
        Spectral density of the offset's random walk, m²/s⁵ (0: a constant per trip).
    wheel_speed_var : float
        σ_v² of the wheel speed (noise and resolution), m²/s².
    map_correlation_m : float
        L_c, the length over which the map's error is one error (its segment length), m.
    **kwargs
        As :class:`~estimators.mass.ffrls.MFFRLS`.

    Attributes
    ----------
    offset_, offset_var_ : ndarray (N,)
        b̂ (m/s²) and its variance.
    prev_speed_ : ndarray (N,)
        Previous wheel speed, m/s (for v̇ when stepped on its own).
    """

    outputs = ("mass_kg", "mass_var_kg2", "offset_mps2", "updated", "gated")

    def __init__(self, forgetting: float = 0.9995, huber_c: float = 200.0, residual_std: float = 150.0,
                 initial_mass_kg: float = 20000.0, initial_mass_std_kg: float = 10000.0, min_speed_mps: float = 3.0,
                 min_excitation_mps2: float = 0.1, gate_brake: bool = True, gate_shifting: bool = True,
                 require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0),
                 initial_offset_std_mps2: float = 0.1, offset_noise: float = 0.0,
                 wheel_speed_var: float = WHEEL_SPEED_VAR, map_correlation_m: float = 50.0):
        owner = type(self).__name__
        require(initial_offset_std_mps2 > 0, owner, "initial_offset_std_mps2", initial_offset_std_mps2, "a std > 0")
        require(offset_noise >= 0, owner, "offset_noise", offset_noise, "a spectral density >= 0")
        require(wheel_speed_var > 0, owner, "wheel_speed_var", wheel_speed_var, "a variance > 0")
        require(map_correlation_m > 0, owner, "map_correlation_m", map_correlation_m, "a length > 0 m")
        self.initial_offset_std_mps2, self.offset_noise = initial_offset_std_mps2, offset_noise
        self.wheel_speed_var, self.map_correlation_m = wheel_speed_var, map_correlation_m
        super().__init__(forgetting=forgetting, huber_c=huber_c, residual_std=residual_std,
                         initial_mass_kg=initial_mass_kg, initial_mass_std_kg=initial_mass_std_kg,
                         min_speed_mps=min_speed_mps, min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake,
                         gate_shifting=gate_shifting, require_sign_agreement=require_sign_agreement,
                         mass_bounds_kg=mass_bounds_kg)

    def _allocate(self, n_slots: int) -> None:
        super()._allocate(n_slots)
        self.offset_, self.offset_var_, self.prev_speed_ = np.empty(n_slots), np.empty(n_slots), np.empty(n_slots)

    def reset(self, slots: np.ndarray) -> None:
        super().reset(slots)
        self.offset_[slots] = 0.0
        self.offset_var_[slots] = self.initial_offset_std_mps2**2
        self.prev_speed_[slots] = np.nan

    def _update_offset(self, frame: Frame, features: FrameFeatures) -> None:
        """One Kalman step of b̂ on r = a − v̇ + v_y r_z − g sin β_map (module docstring)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            coupling = np.nan_to_num(features.yaw_coupling_mps2)  # 0 without a yaw rate
            residual = (frame.accel_long_mps2 - features.speed_rate_mps2 + coupling
                        - GRAVITY * np.sin(frame.map_grade_rad))
            spans = np.maximum(1.0, self.map_correlation_m / (frame.wheel_speed_mps * frame.dt_s))
            noise = 2.0 * self.wheel_speed_var / frame.dt_s**2 + (GRAVITY * frame.map_grade_std_rad) ** 2 * spans
            use = (frame.active & all_finite(residual, noise) & ~frame.brake
                   & (frame.wheel_speed_mps >= self.min_speed_mps))
            predicted = self.offset_var_ + self.offset_noise * frame.dt_s
            gain = predicted / (predicted + noise)
            np.copyto(self.offset_, self.offset_ + gain * (residual - self.offset_), where=use)
            np.copyto(self.offset_var_, (1.0 - gain) * predicted, where=use)

    def _signals(self, frame: Frame, features: FrameFeatures | None) -> tuple[np.ndarray, ...]:
        """y, φ = a − b̂ + f g, present, accept (the offset updated first)."""
        if features is None:
            features = FrameFeatures(frame, self.vehicle_, self.prev_speed_)
        self._update_offset(frame, features)
        remember_wheel_speed(self.prev_speed_, frame)
        y, phi = features.regression_force_N, features.excitation_mps2 - self.offset_
        present = features.regression_present
        with np.errstate(invalid="ignore"):
            accept = present & self.supervision_.accept(features, phi, y)
        return y, phi, present, accept

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        out = super().step(frame, mass_kg, features)
        return {**out, "offset_mps2": self.offset_.copy()}
