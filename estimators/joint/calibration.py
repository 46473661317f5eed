"""The joint EKF with a per-truck torque-gain calibration learned over the truck's trips.

The CAN torque of a truck carries a gain error, T_rep = g T (g per truck,
|g − 1| ≤ a few per cent), which a single trip cannot separate from the
mass: the torque balance sees F_rep / m = F / (m / g), so the joint EKF fed
F_rep converges to g·m.  Across trips the gain stays and the mass changes.
A trip that runs **empty** (a backhaul) has the known mass m_c, the curb
mass (``VehicleParams.curb_mass_kg``), so at its end

.. math::

    r = \\hat g_{used}\\, \\hat m / m_c

is an estimate of g, where m̂ is the filter's mass of that trip computed
with the force F_rep / ĝ_used.  Every trip's mass is at least m_c, so every
trip's r bounds g from above (r ≥ g up to the estimate's noise), and the
smallest r over the trips so far is the empty trip's, if any.  The filter
keeps r_min per truck and, once r_min ≤ 1 + ``gain_limit`` (a trip close
enough to empty that it fits the sensor's gain range), uses

.. math::

    \\hat g = \\max(r_{min}, 1 - \\text{gain\\_limit}), \\qquad F = F_{rep} / \\hat g

from the next trip on.  Until then ĝ = 1 (uncalibrated).

Assumptions: the curb mass is known and the truck runs empty now and then;
a trip loaded with less than ``gain_limit``·m_c is taken for empty and
calibrates g high by up to its load / m_c; a trip's r counts only if its
mass estimate is supported (reported, not NaN) at the trip's end.  The
accelerometer offset is not carried over: its bias part is new every trip.
"""

from __future__ import annotations

import numpy as np

from estimators.base import require
from estimators.features import FrameFeatures
from estimators.joint.ekf import DEFAULT_GATE, DEFAULT_MEASUREMENT_NOISE, DEFAULT_PROCESS_NOISE, JointEKF
from estimators.joint.law import MASS_SCALE_KG, THETA, JointLaw


class CalibratedJointEKF(JointEKF):
    """:class:`~estimators.joint.JointEKF` whose torque gain is calibrated on the truck's empty trips.

    Parameters
    ----------
    gain_limit : float
        Largest torque gain error |g − 1| the calibration believes, 0 < limit < 1.
    **kwargs
        As :class:`~estimators.joint.JointEKF`.

    Attributes
    ----------
    torque_gain_ : ndarray (N,)
        ĝ the force is divided by (1 until calibrated).
    gain_ratio_min_ : ndarray (N,)
        Smallest end-of-trip r = ĝ m̂ / m_c over the truck's trips (inf before the first).
    """

    def __init__(self, process_noise=DEFAULT_PROCESS_NOISE, measurement_noise=DEFAULT_MEASUREMENT_NOISE,
                 gate=DEFAULT_GATE, accel_input_std: float = 0.05, initial_mass_kg: float = 12000.0,
                 initial_mass_std_kg: float = 8000.0, initial_slope_std_rad: float = 0.05,
                 initial_offset_std_mps2: float = 0.1, mass_bounds_kg=(2000.0, 80000.0),
                 support_ratio: float = 0.5, gain_limit: float = 0.1):
        require(0 < gain_limit < 1, type(self).__name__, "gain_limit", gain_limit, "0 < limit < 1")
        self.gain_limit = gain_limit
        super().__init__(process_noise=process_noise, measurement_noise=measurement_noise, gate=gate,
                         accel_input_std=accel_input_std, initial_mass_kg=initial_mass_kg,
                         initial_mass_std_kg=initial_mass_std_kg, initial_slope_std_rad=initial_slope_std_rad,
                         initial_offset_std_mps2=initial_offset_std_mps2, mass_bounds_kg=mass_bounds_kg,
                         support_ratio=support_ratio)

    def _allocate(self, n_slots: int) -> None:
        super()._allocate(n_slots)
        self.torque_gain_ = np.empty(n_slots)
        self.gain_ratio_min_ = np.empty(n_slots)

    def reset(self, slots: np.ndarray) -> None:
        super().reset(slots)
        self.torque_gain_[slots] = 1.0
        self.gain_ratio_min_[slots] = np.inf

    def start_trip(self, slots: np.ndarray) -> None:
        """Fold the finished trip's r into r_min, calibrate ĝ if r_min fits the gain range, reset the trip state."""
        slots = np.asarray(slots)
        theta_var = self.P_[THETA, THETA, slots]
        supported = theta_var <= (self.support_ratio * self.prior_std[THETA]) ** 2
        ratio = self.torque_gain_[slots] * MASS_SCALE_KG / self.x_[THETA, slots] / self.vehicle_.curb_mass_kg[slots]
        usable = supported & np.isfinite(ratio)
        ratio_min = np.where(usable, np.minimum(self.gain_ratio_min_[slots], ratio), self.gain_ratio_min_[slots])
        self.gain_ratio_min_[slots] = ratio_min
        fits = ratio_min <= 1.0 + self.gain_limit
        self.torque_gain_[slots] = np.where(fits, np.maximum(ratio_min, 1.0 - self.gain_limit),
                                            self.torque_gain_[slots])
        JointEKF.reset(self, slots)

    def _law(self, features: FrameFeatures) -> JointLaw:
        law = super()._law(features)
        law.force_N = law.force_N / self.torque_gain_
        return law
