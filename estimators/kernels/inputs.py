"""The arrays a kernel call reads: rows of frame signals and their shared features.

A live step is N rows, row i = slot i; a replay or a user's log is a run of
rows, each naming its slot and its step length.  The frame-derived features
(regression force, excitation, the dynamic model's terms) are those of
:class:`~estimators.features.FrameFeatures`, computed by numpy once for all
the kernels of the call; the differentiated wheel speed is not among them:
each kernel takes it from its own previous wheel speed, as each numpy
estimator does.  Every array is handed to numba C-contiguous and writable
(numba compiles a separate kernel for read-only or strided arrays).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from estimators.features import FrameFeatures
from estimators.joint.law import JointLaw
from estimators.mass import drivetrain_terms


def kernel_array(values: np.ndarray, dtype: type) -> np.ndarray:
    """``values`` as a C-contiguous, writable array of ``dtype`` (a copy only when needed)."""
    array = np.ascontiguousarray(values, dtype=dtype)
    return array if array.flags.writeable else array.copy()


class RowInputs:
    """Rows of a kernel call.

    Parameters
    ----------
    features : FrameFeatures
        Features of a frame whose arrays are the rows (length R), on the rows' vehicle constants.
    slots : ndarray of int (R,)
        Slot of the learned state each row steps.
    dt_s : ndarray (R,)
        Step length of each row, s.
    mass_true_kg : ndarray (R,)
        True mass of each row's truck (the ``"true"`` mass source), kg.
    t_s : ndarray (R,), optional
        Time of each row, s; default the frame's time ``features.frame.t_s`` for every row.
    """

    def __init__(self, features: FrameFeatures, slots: np.ndarray, dt_s: np.ndarray, mass_true_kg: np.ndarray,
                 t_s: np.ndarray | None = None):
        self.features = features
        self.slots = kernel_array(slots, np.int64)
        self.dt = kernel_array(dt_s, np.float64)
        self.mass_true_kg = mass_true_kg
        self.n_rows = self.slots.shape[0]
        self.t = kernel_array(np.full(self.n_rows, features.frame.t_s) if t_s is None else t_s, np.float64)

    @classmethod
    def of_step(cls, features: FrameFeatures) -> RowInputs:
        """The N rows of one live step: row i is slot i, every row the frame's Δt."""
        n_slots = features.frame.n_slots
        return cls(features, np.arange(n_slots), np.full(n_slots, features.frame.dt_s),
                   features.vehicle.mass_true_kg)

    def _float(self, values: np.ndarray) -> np.ndarray:
        return kernel_array(values, np.float64)

    def _flag(self, values: np.ndarray) -> np.ndarray:
        return kernel_array(values, np.bool_)

    @cached_property
    def active(self) -> np.ndarray:
        return self._flag(self.features.frame.active)

    @cached_property
    def speed(self) -> np.ndarray:
        return self._float(self.features.frame.wheel_speed_mps)

    @cached_property
    def accel(self) -> np.ndarray:
        return self._float(self.features.frame.accel_long_mps2)

    @cached_property
    def brake(self) -> np.ndarray:
        return self._flag(self.features.frame.brake)

    @cached_property
    def shifting(self) -> np.ndarray:
        return self._flag(self.features.frame.shifting)

    @cached_property
    def force(self) -> np.ndarray:
        """y = F_t − ½ρC_dA v², N."""
        return self._float(self.features.regression_force_N)

    @cached_property
    def excitation(self) -> np.ndarray:
        """φ = a_sen + f g, m/s²."""
        return self._float(self.features.excitation_mps2)

    @cached_property
    def regression_present(self) -> np.ndarray:
        return self._flag(self.features.regression_present)

    @cached_property
    def rolling_accel(self) -> np.ndarray:
        return self._float(self.features.rolling_accel_mps2)

    @cached_property
    def traction(self) -> np.ndarray:
        return self._float(self.features.traction_force_N)

    @cached_property
    def yaw_coupling(self) -> np.ndarray:
        return self._float(self.features.yaw_coupling_mps2)

    @cached_property
    def cornering(self) -> np.ndarray:
        return self._float(self.features.cornering_drag_per_mass_mps2)

    @cached_property
    def aero(self) -> np.ndarray:
        return self._float(self.features.aero_coefficient)

    @cached_property
    def rolling(self) -> np.ndarray:
        return self._float(self.features.vehicle.rolling_resistance)

    @cached_property
    def sin_steer(self) -> np.ndarray:
        return self._float(self.features.sin_steer)

    @cached_property
    def traction_known(self) -> np.ndarray:
        return self._flag(self.features.traction_known)

    @cached_property
    def gear_ratio(self) -> np.ndarray:
        return self._float(self.features.frame.gear_ratio)

    @cached_property
    def engine_speed(self) -> np.ndarray:
        return self._float(self.features.frame.engine_speed_rpm)

    @cached_property
    def drivetrain(self) -> tuple[np.ndarray, ...]:
        """ShiftMass's state-free terms of every row: gear-imposed engine speed (rpm), m_rot with the clutch
        closed and open (kg), drag (N) (:func:`~estimators.mass.transient.drivetrain_terms`)."""
        terms = drivetrain_terms(self.features.frame, self.features.vehicle)
        return tuple(self._float(terms[name]) for name in ("wheel_rpm", "coupled", "wheels", "drag"))

    @cached_property
    def joint_law(self) -> JointLaw:
        """The joint EKF's law of every row (:meth:`JointLaw.from_features`)."""
        return JointLaw.from_features(self.features)
