"""The single-model slope filter, composed of a vehicle model, a filter algebra, a gate and a monitor.

One step of :class:`SlopeFilter`, for all slots at once:

1. the **model** (:mod:`estimators.slope.models`) gives the step's
   acceleration law α and the slots where its inputs are usable;
2. the **algebra** (:mod:`estimators.slope.algebra`) predicts with
   f(x) = [v + Δt α, β] and Q, and computes the update with h(x) = [v, α], R
   and its NIS;
3. the **gate** (:mod:`estimators.slope.gate`) keeps the update where the NIS
   is within its bounds, the prediction elsewhere;
4. the **monitor** (:mod:`estimators.slope.monitor`) re-initialises the slots
   whose measurements it has seen rejected for ``reset_after_s``.

The registry's 2×2 grid fixes the model (the class: :class:`SlopeFilter`
for the kinematic model, :class:`DynamicSlopeFilter` for the dynamic one,
which adds ``compensator_weight``) and the algebra (a class attribute).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.kernels import step_alone
from estimators.slope.algebra import CUBATURE, LINEARISED, Algebra
from estimators.slope.gate import PAPER_GATE
from estimators.slope.gaussian import PAPER_MEASUREMENT_NOISE, PAPER_PROCESS_NOISE, GaussianSlopeEstimator
from estimators.slope.models import PAPER_COMPENSATOR_WEIGHT, DynamicModel, KinematicModel, validated_compensator_weight
from estimators.slope.monitor import DEFAULT_RESET_AFTER_S


class SlopeFilter(GaussianSlopeEstimator):
    """One Gaussian filter on one vehicle model (here the kinematic one), with ``algebra`` fixed by the kind.

    Parameters are those of :class:`~estimators.slope.gaussian.GaussianSlopeEstimator`.

    Attributes
    ----------
    state_ : ndarray (5, N)
        Rows v, β, P00, P01, P11; views v_, b_, P00_, P01_, P11_ (m/s, rad, covariance entries).
    prev_speed_ : ndarray (N,)
        Previous wheel speed, for a_x, m/s.
    model_ : KinematicModel or DynamicModel
        The vehicle model built at :meth:`bind`.
    gate_, monitor_
        The chi-square gate and the divergence monitor (with its clock per slot).
    """

    outputs = ("slope_rad", "slope_var_rad2", "updated", "gated", "reset")
    #: The filter algebra: :data:`~estimators.slope.algebra.CUBATURE` or :data:`~estimators.slope.algebra.LINEARISED`.
    algebra: ClassVar[Algebra]

    def _make_model(self) -> KinematicModel | DynamicModel:
        """The vehicle model of this filter."""
        return KinematicModel()

    def _allocate(self, n_slots: int) -> None:
        self._allocate_gaussian((n_slots,))
        self.model_ = self._make_model()

    def reset(self, slots: np.ndarray) -> None:
        self._reset_gaussian(slots)

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        mass = self._checked_mass(self.model_, mass_kg)
        compiled = step_alone(self, frame, mass, features)
        if compiled is not None:
            return compiled
        features = self._features(frame, features)
        z_speed, z_accel, present = self._measurements(features, self.v_)
        dt, R = frame.dt_s, self.measurement_noise
        with np.errstate(invalid="ignore", divide="ignore"):
            law, usable = self.model_.law(features, mass, self.v_, self.b_, R)
            valid = present & usable
            prior = self.algebra.predict(self.state_, law, dt, self.step_process_noise(dt), out=self._prior)
            _, nis, _ = self.algebra.update(prior, law, z_speed, z_accel, R, out=self._posterior)
            accept = valid & self.gate_.accepts(nis)
            self._store(valid, accept)
            diverged = self._recover_diverged(valid, accept, dt, law, z_speed, z_accel)
        return {"slope_rad": self.b_.copy(), "slope_var_rad2": self.P11_.copy(),
                "updated": accept, "gated": valid & ~accept, "reset": diverged}


class DynamicSlopeFilter(SlopeFilter):
    """:class:`SlopeFilter` on the compensated dynamic model (paper §4.1-4.2); needs the mass estimate.

    Parameters
    ----------
    compensator_weight : tuple of 6 float or None
        γ of the minimum-model-error compensator (paper 0.5e-2 each); None: off.
    process_noise, measurement_noise, gate, initial_speed_var, initial_slope_std_rad, process_noise_basis, reset_after_s
        As :class:`SlopeFilter`.
    """

    needs_mass = True

    def __init__(self, process_noise=PAPER_PROCESS_NOISE, measurement_noise=PAPER_MEASUREMENT_NOISE,
                 gate=PAPER_GATE, compensator_weight: tuple[float, ...] | None = PAPER_COMPENSATOR_WEIGHT,
                 initial_speed_var: float = 1.0,
                 initial_slope_std_rad: float = 0.05, process_noise_basis: str = "step",
                 reset_after_s: float = DEFAULT_RESET_AFTER_S):
        super().__init__(process_noise=process_noise, measurement_noise=measurement_noise, gate=gate,
                         initial_speed_var=initial_speed_var, initial_slope_std_rad=initial_slope_std_rad,
                         process_noise_basis=process_noise_basis, reset_after_s=reset_after_s)
        self.compensator_weight = validated_compensator_weight(type(self).__name__, compensator_weight)

    def _make_model(self) -> DynamicModel:
        return DynamicModel(self.compensator_weight)


class CKFKinematic(SlopeFilter):
    """Cubature Kalman filter on the kinematic (accelerometer) model."""

    algebra = CUBATURE


class EKFKinematic(SlopeFilter):
    """Extended Kalman filter on the kinematic (accelerometer) model (the paper's EKF comparison)."""

    algebra = LINEARISED


class CKFDynamic(DynamicSlopeFilter):
    """Cubature Kalman filter on the compensated dynamic model (paper §4.1-4.2)."""

    algebra = CUBATURE


class EKFDynamic(DynamicSlopeFilter):
    """Extended Kalman filter on the compensated dynamic model (the paper's EKF comparison)."""

    algebra = LINEARISED
