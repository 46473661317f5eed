"""GNSS speed over ground and altitude as a truck's receiver reports them, batched over slots.

A fix comes every k = max(1, round(1 / (rate·Δt))) frames (Δt_f = k·Δt);
between fixes both signals are NaN.  At a fix

.. math::

    v_{gnss} = |v_x \\cos\\beta + \\sigma_v n_1|, \\qquad
    h_{gnss} = z + d + j + \\sigma_w n_2,

with z the true altitude of the truck's front, d a first-order Gauss-Markov
error (stationary σ_d, correlation time τ_d),

.. math::

    d \\leftarrow \\phi_d d + \\sigma_d \\sqrt{1 - \\phi_d^2}\\, n_3, \\qquad \\phi_d = e^{-\\Delta t_f/\\tau_d},

drawn from its stationary distribution at the start of each trip, and j the
jumps: with probability λ·Δt_f per fix (λ jumps per hour) j gains a
N(0, σ_j²) step, and j fades as j ← e^{−Δt_f/τ_j} j.  Random numbers are
counter-based (:mod:`runner.truck.noise`), so a truck's errors depend only on
the seed, its trip key and its own sample count.
"""

from __future__ import annotations

import numpy as np

from runner.truck.noise import normals, uniforms
from runner.truck.sensor_config import SensorConfig

#: Noise channels of the GNSS model (after the six of runner.truck.sensors).
_SPEED, _ALTITUDE, _DRIFT, _JUMP_SIZE = 7, 8, 9, 10
_NORMAL_CHANNELS = np.array([_SPEED, _ALTITUDE, _DRIFT, _JUMP_SIZE], dtype=np.uint64)
_JUMP_EVENT = np.array([11], dtype=np.uint64)


class GnssReceiver:
    """The GNSS error states of ``n_slots`` trucks.

    Attributes
    ----------
    drift_m_, jump_m_ : ndarray (N,)
        The slowly varying altitude error d and the fading jump offset j, m.
    """

    def __init__(self, n_slots: int, config: SensorConfig):
        self.config = config
        self.drift_m_ = np.zeros(n_slots)
        self.jump_m_ = np.zeros(n_slots)

    def start_trip(self, slots: np.ndarray, initial_drift_normal: np.ndarray) -> None:
        """Fresh error states: d from its stationary distribution (``initial_drift_normal`` standard normal), j = 0."""
        self.drift_m_[slots] = self.config.gnss_altitude_drift_std_m * initial_drift_normal
        self.jump_m_[slots] = 0.0

    def fix_every(self, dt: float) -> int:
        """Frames k = max(1, round(1 / (rate·Δt))) from one fix to the next."""
        return max(1, round(1.0 / (self.config.gnss_rate_hz * dt)))

    def read(self, dt: float, active: np.ndarray, key: np.ndarray, sample: np.ndarray, speed_mps: np.ndarray,
             slope_rad: np.ndarray, altitude_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(speed over ground, altitude) of every slot at this frame, NaN where there is no fix."""
        c = self.config
        every = self.fix_every(dt)
        fix = active & (sample % np.uint64(every) == 0)
        if not fix.any():
            nan = np.full(active.shape, np.nan)
            return nan, nan.copy()
        dt_fix = every * dt
        noise = normals(key, sample, _NORMAL_CHANNELS)
        phi = np.exp(-dt_fix / c.gnss_altitude_drift_time_s)
        drift = phi * self.drift_m_ + c.gnss_altitude_drift_std_m * np.sqrt(1.0 - phi * phi) * noise[:, 2]
        jumped = uniforms(key, sample, _JUMP_EVENT)[:, 0] < c.gnss_altitude_jump_rate_per_h * dt_fix / 3600.0
        jump = np.exp(-dt_fix / c.gnss_altitude_jump_time_s) * self.jump_m_ + np.where(
            jumped, c.gnss_altitude_jump_std_m * noise[:, 3], 0.0)
        np.copyto(self.drift_m_, drift, where=fix)
        np.copyto(self.jump_m_, jump, where=fix)
        speed = np.abs(speed_mps * np.cos(slope_rad) + c.gnss_speed_noise_mps * noise[:, 0])
        altitude = altitude_m + self.drift_m_ + self.jump_m_ + c.gnss_altitude_noise_m * noise[:, 1]
        return np.where(fix, speed, np.nan), np.where(fix, altitude, np.nan)
