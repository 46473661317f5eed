r"""MFFRLS on high-pass filtered signals, updated only while they are well excited.

After Fathy, Kang & Stein (2008, "Online vehicle mass estimation using
recursive least squares and supervisory data extraction", ACC): the force
balance y = m φ + d holds with a disturbance d that changes slowly (the
accelerometer offset −m b, grade and rolling-resistance model errors,
wind), so the same first-order high-pass filter applied to both sides,

.. math::

    x^{hp}_k = a\,(x^{hp}_{k-1} + x_k - x_{k-1}), \qquad a = \frac{\tau}{\tau + \Delta t},

gives y^hp ≈ m φ^hp with the slow part of d removed; the regression runs on
(y^hp, φ^hp) and accepts a sample only while |φ^hp| ≥ ``min_excitation_mps2``
(a well-excited window: throttle changes, accelerations, shifts' recovery),
besides the speed, brake and shift gates of MFFRLS.

The filters run over the samples the motion gate lets through; a sample it
stops (braking, shifting, slow, a missing reading) restarts them (the next
usable sample sets x^hp = 0), because a brake force or a shift in the
difference x_k − x_{k−1} is no part of y = m φ.  An inactive slot keeps its
filter state.  τ = ``highpass_time_constant_s``.
"""

from __future__ import annotations

import numpy as np

from estimators.base import require
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.mass.ffrls import MFFRLS


class ExcitedMFFRLS(MFFRLS):
    """MFFRLS on high-pass filtered force and excitation, in well-excited windows (module docstring).

    Parameters
    ----------
    highpass_time_constant_s : float
        τ of the high-pass filters, s (> 0).
    min_excitation_mps2 : float
        Smallest |φ^hp| of an accepted sample, m/s².
    **kwargs
        As :class:`~estimators.mass.ffrls.MFFRLS`.

    Attributes
    ----------
    force_hp_, excitation_hp_ : ndarray (N,)
        y^hp (N) and φ^hp (m/s²), NaN after a restart.
    previous_force_, previous_excitation_ : ndarray (N,)
        y and φ of the previous usable sample (NaN after a restart).
    """

    def __init__(self, forgetting: float = 0.9995, huber_c: float = 200.0, highpass_time_constant_s: float = 10.0,
                 residual_std: float = 150.0, initial_mass_kg: float = 20000.0,
                 initial_mass_std_kg: float = 10000.0, min_speed_mps: float = 3.0,
                 min_excitation_mps2: float = 0.1, gate_brake: bool = True, gate_shifting: bool = True,
                 require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0)):
        require(highpass_time_constant_s > 0, type(self).__name__, "highpass_time_constant_s",
                highpass_time_constant_s, "a time constant > 0 s")
        self.highpass_time_constant_s = highpass_time_constant_s
        super().__init__(forgetting=forgetting, huber_c=huber_c, residual_std=residual_std,
                         initial_mass_kg=initial_mass_kg, initial_mass_std_kg=initial_mass_std_kg,
                         min_speed_mps=min_speed_mps, min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake,
                         gate_shifting=gate_shifting, require_sign_agreement=require_sign_agreement,
                         mass_bounds_kg=mass_bounds_kg)

    def _allocate(self, n_slots: int) -> None:
        super()._allocate(n_slots)
        for name in ("force_hp_", "excitation_hp_", "previous_force_", "previous_excitation_"):
            setattr(self, name, np.empty(n_slots))

    def reset(self, slots: np.ndarray) -> None:
        super().reset(slots)
        for state in (self.force_hp_, self.excitation_hp_, self.previous_force_, self.previous_excitation_):
            state[slots] = np.nan

    def _signals(self, frame: Frame, features: FrameFeatures | None) -> tuple[np.ndarray, ...]:
        """y^hp, φ^hp, present, accept; advances (or restarts) the high-pass filters of the step's slots."""
        if features is None:
            features = FrameFeatures(frame, self.vehicle_)
        y, phi, present = features.regression_force_N, features.excitation_mps2, features.regression_present
        s = self.supervision_
        usable = present & features.motion_gate(s.min_speed_mps, s.gate_brake, s.gate_shifting)
        a = self.highpass_time_constant_s / (self.highpass_time_constant_s + frame.dt_s)
        with np.errstate(invalid="ignore"):
            fresh = np.isnan(self.previous_force_)
            y_hp = np.where(fresh, 0.0, a * (self.force_hp_ + y - self.previous_force_))
            phi_hp = np.where(fresh, 0.0, a * (self.excitation_hp_ + phi - self.previous_excitation_))
        restart = frame.active & ~usable
        for state, value in ((self.force_hp_, y_hp), (self.excitation_hp_, phi_hp), (self.previous_force_, y),
                             (self.previous_excitation_, phi)):
            np.copyto(state, value, where=usable)
            state[restart] = np.nan
        with np.errstate(invalid="ignore"):
            accept = usable & ~fresh & s.accept(features, phi_hp, y_hp)
        return y_hp, phi_hp, present, accept
