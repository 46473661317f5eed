r"""Huber-weighted RLS whose threshold follows a running robust scale of the residual.

The paper's MFFRLS weighs a residual r by ψ = min(1, c/|r|) with a fixed
c in N.  Here the threshold is relative to the residual's own scale,

.. math::

    \psi_k = \min\Big(1, \frac{k_H \hat\sigma_{k-1}}{|r_k|}\Big), \qquad
    \hat\sigma = \mathrm{MAD} / 0.6745 ,

with k_H = ``huber_k`` (1.345 gives 95 % efficiency at Gaussian residuals)
and MAD the running median of |r| over the accepted samples, tracked by the
multiplicative stochastic-approximation recursion

.. math::

    \mathrm{MAD}_k = \mathrm{MAD}_{k-1} \exp\big(\gamma\, \mathrm{sign}(|r_k| - \mathrm{MAD}_{k-1})\big),
    \qquad \gamma = 1 - \lambda_s ,

whose fixed point is the median of |r| (as many samples above as below),
whose step is relative (scale-free) and whose influence per sample is
bounded by e^{±γ}, so an outlier moves the scale no more than an ordinary
sample does (λ_s = ``scale_forgetting``; the relative noise of the scale is
about √(γ/2)).  The median is of |r| about zero, so a residual with a
non-zero mean raises the scale rather than being clipped by it.

The regression, supervision and covariance are those of the base class
(:class:`~estimators.mass.ffrls.MFFRLS`, :class:`~estimators.mass.offset.MFFRLSOffset`);
only the threshold c changes from step to step, set from the scale before
the step's sample, which then updates the scale.
"""

from __future__ import annotations

import numpy as np

from estimators.base import require
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.mass.ffrls import MFFRLS
from estimators.mass.offset import MFFRLSOffset

#: MAD / σ of a zero-mean Gaussian.
MAD_PER_SIGMA = 0.6744897501960817


class _ScaledHuber:
    """The running robust scale and the Huber weight relative to it (mixed into an MFFRLS class).

    The class it is mixed into defines ``_residual(features)``, the residual r before the step's update.
    """

    huber_k: float
    scale_forgetting: float
    initial_scale_N: float

    def _validate_scale(self, huber_k: float, scale_forgetting: float, initial_scale_N: float) -> None:
        owner = type(self).__name__
        require(huber_k > 0, owner, "huber_k", huber_k, "a positive multiple of the residual scale")
        require(0 < scale_forgetting < 1, owner, "scale_forgetting", scale_forgetting, "0 < λ_s < 1")
        require(initial_scale_N > 0, owner, "initial_scale_N", initial_scale_N, "a positive residual scale in N")
        self.huber_k, self.scale_forgetting, self.initial_scale_N = huber_k, scale_forgetting, initial_scale_N

    @property
    def residual_scale_N(self) -> np.ndarray:
        """σ̂ = MAD / 0.6745 per slot, N."""
        return self.residual_mad_ / MAD_PER_SIGMA

    def huber_weight(self, residual: np.ndarray) -> np.ndarray:
        """ψ = min(1, k_H σ̂ / |r|)."""
        return np.minimum(1.0, self.huber_k * self.residual_scale_N / np.maximum(np.abs(residual), 1e-300))

    def _allocate(self, n_slots: int) -> None:
        super()._allocate(n_slots)
        self.residual_mad_ = np.empty(n_slots)

    def reset(self, slots: np.ndarray) -> None:
        super().reset(slots)
        self.residual_mad_[slots] = self.initial_scale_N * MAD_PER_SIGMA

    def _reference_step(self, frame: Frame, features: FrameFeatures | None) -> dict[str, np.ndarray]:
        """The base class's step with ψ from the current scale; then the accepted residuals update the scale."""
        features = FrameFeatures(frame, self.vehicle_) if features is None else features
        with np.errstate(invalid="ignore"):
            residual = self._residual(features)
        out = super()._reference_step(frame, features)
        self._track_scale(residual, out["updated"])
        return out

    def _track_scale(self, residual: np.ndarray, accepted: np.ndarray) -> None:
        """MAD ← MAD·exp(γ·sign(|r| − MAD)) in the accepted slots."""
        gamma = 1.0 - self.scale_forgetting
        with np.errstate(invalid="ignore"):
            moved = self.residual_mad_ * np.exp(gamma * np.sign(np.abs(residual) - self.residual_mad_))
        np.copyto(self.residual_mad_, moved, where=accepted)


class ScaledMFFRLS(_ScaledHuber, MFFRLS):
    """MFFRLS with the Huber threshold k_H·σ̂ of a running MAD scale (module docstring).

    Parameters
    ----------
    huber_k : float
        Threshold in units of the residual scale σ̂ (> 0).
    scale_forgetting : float
        λ_s of the scale recursion, 0 < λ_s < 1 (step γ = 1 − λ_s per accepted sample).
    initial_scale_N : float
        σ̂ of a new truck, N.
    **kwargs
        As :class:`~estimators.mass.ffrls.MFFRLS` (without ``huber_c``).

    Attributes
    ----------
    residual_mad_ : ndarray (N,)
        Running median of |r|, N.
    """

    def __init__(self, forgetting: float = 0.9995, huber_k: float = 1.345, scale_forgetting: float = 0.995,
                 initial_scale_N: float = 1000.0, residual_std: float = 150.0, initial_mass_kg: float = 20000.0,
                 initial_mass_std_kg: float = 10000.0, min_speed_mps: float = 3.0,
                 min_excitation_mps2: float = 0.1, gate_brake: bool = True, gate_shifting: bool = True,
                 require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0)):
        self._validate_scale(huber_k, scale_forgetting, initial_scale_N)
        super().__init__(forgetting=forgetting, residual_std=residual_std, initial_mass_kg=initial_mass_kg,
                         initial_mass_std_kg=initial_mass_std_kg, min_speed_mps=min_speed_mps,
                         min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake, gate_shifting=gate_shifting,
                         require_sign_agreement=require_sign_agreement, mass_bounds_kg=mass_bounds_kg)
        del self.huber_c  # the base class's fixed threshold; huber_k·σ̂ replaces it

    def _residual(self, features: FrameFeatures) -> np.ndarray:
        """r = y − m̂ φ before the step's update, N."""
        return features.regression_force_N - features.excitation_mps2 * self.theta_


class ScaledMFFRLSOffset(_ScaledHuber, MFFRLSOffset):
    """MFFRLSOffset (mass and force offset) with the Huber threshold k_H·σ̂ of a running MAD scale.

    Parameters
    ----------
    huber_k, scale_forgetting, initial_scale_N
        As :class:`ScaledMFFRLS`.
    **kwargs
        As :class:`~estimators.mass.offset.MFFRLSOffset` (without ``huber_c``).

    Attributes
    ----------
    residual_mad_ : ndarray (N,)
        Running median of |r| = |y − m̂φ − ĉ|, N.
    """

    def __init__(self, forgetting: float = 0.9995, huber_k: float = 1.345, scale_forgetting: float = 0.995,
                 initial_scale_N: float = 1000.0, residual_std: float = 150.0, initial_mass_kg: float = 20000.0,
                 initial_mass_std_kg: float = 10000.0, initial_offset_std_mps2: float = 0.1,
                 min_speed_mps: float = 3.0, min_excitation_mps2: float = 0.1, gate_brake: bool = True,
                 gate_shifting: bool = True, require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0),
                 offset_min_spread_mps2: float = 0.1, offset_min_samples: float = 100.0):
        self._validate_scale(huber_k, scale_forgetting, initial_scale_N)
        super().__init__(forgetting=forgetting, residual_std=residual_std, initial_mass_kg=initial_mass_kg,
                         initial_mass_std_kg=initial_mass_std_kg, initial_offset_std_mps2=initial_offset_std_mps2,
                         min_speed_mps=min_speed_mps, min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake,
                         gate_shifting=gate_shifting, require_sign_agreement=require_sign_agreement,
                         mass_bounds_kg=mass_bounds_kg, offset_min_spread_mps2=offset_min_spread_mps2,
                         offset_min_samples=offset_min_samples)
        del self.huber_c  # the base class's fixed threshold; huber_k·σ̂ replaces it

    def _residual(self, features: FrameFeatures) -> np.ndarray:
        """r = y − m̂ φ − ĉ before the step's update, N."""
        return features.regression_force_N - features.excitation_mps2 * self.theta_ - self.c_
