"""Forgetting-factor RLS mass estimators FFRLS and MFFRLS (Liu 2025), batched over slots.

Both regress the longitudinal force balance (Liu 2025, eqs. 9-11)

.. math::

    y = \\frac{T i_g i_0 \\eta}{r_e} - \\tfrac12 C_d A \\rho v_x^2, \\qquad
    \\varphi = a_{sen} + f g, \\qquad y = \\varphi\\, m + e ,

where :math:`a_{sen}` is the longitudinal accelerometer (specific force, so
the slope and :math:`v_y r_z` cancel out of it).

* :class:`FFRLS` -- scalar RLS with forgetting factor λ:
  :math:`r_k = y_k - \\varphi_k \\theta_{k-1}`,
  :math:`L_k = P_{k-1}\\varphi_k / (\\lambda + \\varphi_k^2 P_{k-1})`,
  :math:`\\theta_k = \\theta_{k-1} + L_k r_k`,
  :math:`P_k = (1 - L_k \\varphi_k) P_{k-1} / \\lambda`.
* :class:`MFFRLS` -- the paper's Huber-weighted version:
  :math:`\\psi_k = \\min(1, c/|r_k|)`, :math:`\\theta_k = \\theta_{k-1} + L_k \\psi_k r_k`,
  :math:`P_k = (1 - \\psi_k L_k \\varphi_k) P_{k-1}/\\lambda`.

After every update θ is projected onto ``mass_bounds_kg``
(:mod:`estimators.mass.supervision`).  P is the RLS matrix for unit residual
variance, so the reported parameter variance is ``residual_std² · P``; the
initial P is chosen so that this equals the declared initial standard
deviation.

Default prior: ``initial_mass_kg = 20000`` is the middle of the 6-40 t truck
classes and ``initial_mass_std_kg = 10000`` puts both ends within 2σ, so the
prior never argues with the data for long.  ``residual_std = 150`` N is of
the order of the torque noise of the regression force; it also sets P₀ and
hence the first steps' gain, in the units of the paper's Huber c = 200 N
(docs/findings/mass_rls.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from estimators.base import TORQUE_BALANCE_SIGNALS, Estimator, require
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.kernels import step_alone
from estimators.mass.supervision import MassSupervision, validate_regression, validated_mass_bounds


class _ForceRegression(Estimator):
    """Shared part of the regressions y = φ m (+ c): signals, supervision, gating flags."""

    quantity = "mass"
    requires: ClassVar[Mapping[str, tuple[str, ...]]] = {"mass": (*TORQUE_BALANCE_SIGNALS, "accel_long_mps2")}

    def _signals(self, frame: Frame, features: FrameFeatures | None) -> tuple[np.ndarray, ...]:
        """y, φ, present (usable reading), accept (present and not gated by supervision).

        y, φ and present are the frame's shared features (computed here when ``features`` is None).
        """
        if features is None:
            features = FrameFeatures(frame, self.vehicle_)
        y, phi, present = features.regression_force_N, features.excitation_mps2, features.regression_present
        with np.errstate(invalid="ignore"):
            accept = present & self.supervision_.accept(features, phi, self._mass_force(y))
        return y, phi, present, accept

    def _mass_force(self, y: np.ndarray) -> np.ndarray:
        """The part of y that the mass term m φ explains (all of it here)."""
        return y

    def _supervision(self) -> MassSupervision:
        return MassSupervision(min_speed_mps=self.min_speed_mps, min_excitation_mps2=self.min_excitation_mps2,
                               gate_brake=self.gate_brake, gate_shifting=self.gate_shifting,
                               require_sign_agreement=self.require_sign_agreement)


class FFRLS(_ForceRegression):
    """Forgetting-factor RLS mass estimator (scalar θ = m).

    Parameters
    ----------
    forgetting : float
        Forgetting factor λ, 0.9 < λ <= 1.
    residual_std : float
        Standard deviation σ_e of the regression residual, N (scales P to a variance).
    initial_mass_kg, initial_mass_std_kg : float
        Prior mean and standard deviation of the mass of a new truck, kg.
    min_speed_mps, min_excitation_mps2, gate_brake, gate_shifting, require_sign_agreement
        Supervisory gating, see :class:`~estimators.mass.supervision.MassSupervision`.
    mass_bounds_kg : (float, float)
        Physical range the mass estimate is projected onto after every update, kg.

    Attributes
    ----------
    theta_ : ndarray (N,)
        Mass estimate, kg.
    P_ : ndarray (N,)
        RLS covariance for unit residual variance, kg²/N².
    """

    outputs = ("mass_kg", "mass_var_kg2", "updated", "gated")

    def __init__(self, forgetting: float = 0.9995, residual_std: float = 150.0, initial_mass_kg: float = 20000.0,
                 initial_mass_std_kg: float = 10000.0, min_speed_mps: float = 3.0,
                 min_excitation_mps2: float = 0.1, gate_brake: bool = True, gate_shifting: bool = True,
                 require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0)):
        owner = type(self).__name__
        validate_regression(owner, forgetting=forgetting, residual_std=residual_std, initial_mass_kg=initial_mass_kg,
                            initial_mass_std_kg=initial_mass_std_kg, min_speed_mps=min_speed_mps,
                            min_excitation_mps2=min_excitation_mps2)
        self.mass_bounds_kg = validated_mass_bounds(owner, mass_bounds_kg, initial_mass_kg)
        self.require_sign_agreement = bool(require_sign_agreement)
        self.forgetting = forgetting
        self.residual_std = residual_std
        self.initial_mass_kg = initial_mass_kg
        self.initial_mass_std_kg = initial_mass_std_kg
        self.min_speed_mps = min_speed_mps
        self.min_excitation_mps2 = min_excitation_mps2
        self.gate_brake = gate_brake
        self.gate_shifting = gate_shifting
        self.supervision_ = self._supervision()

    def _allocate(self, n_slots: int) -> None:
        self.theta_ = np.empty(n_slots)
        self.P_ = np.empty(n_slots)

    def reset(self, slots: np.ndarray) -> None:
        self.theta_[slots] = self.initial_mass_kg
        self.P_[slots] = (self.initial_mass_std_kg / self.residual_std) ** 2

    def huber_weight(self, residual: np.ndarray) -> np.ndarray | float:
        """Weight ψ of a residual; 1 for plain least squares."""
        return 1.0

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        compiled = step_alone(self, frame, mass_kg, features)
        return compiled if compiled is not None else self._reference_step(frame, features)

    def _reference_step(self, frame: Frame, features: FrameFeatures | None) -> dict[str, np.ndarray]:
        """The numpy step (module docstring), the reference of the compiled one."""
        y, phi, present, accept = self._signals(frame, features)
        lam = self.forgetting
        with np.errstate(invalid="ignore"):
            r = y - phi * self.theta_
            psi = self.huber_weight(r)
            gain = self.P_ * phi / (lam + phi * phi * self.P_)
            theta = np.clip(self.theta_ + gain * psi * r, *self.mass_bounds_kg)
            P = (1.0 - psi * gain * phi) * self.P_ / lam
        np.copyto(self.theta_, theta, where=accept)
        np.copyto(self.P_, P, where=accept)
        return {
            "mass_kg": self.theta_.copy(),
            "mass_var_kg2": self.P_ * self.residual_std**2,
            "updated": accept,
            "gated": present & ~accept,
        }


class MFFRLS(FFRLS):
    """The paper's M-estimation FFRLS: FFRLS with the Huber weight ψ = min(1, c/|r|).

    Parameters
    ----------
    huber_c : float
        Huber threshold c on the residual r, N (paper: 200).
    **kwargs
        As :class:`FFRLS`.
    """

    def __init__(self, forgetting: float = 0.9995, huber_c: float = 200.0, residual_std: float = 150.0,
                 initial_mass_kg: float = 20000.0, initial_mass_std_kg: float = 10000.0,
                 min_speed_mps: float = 3.0, min_excitation_mps2: float = 0.1, gate_brake: bool = True,
                 gate_shifting: bool = True, require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0)):
        require(huber_c > 0, type(self).__name__, "huber_c", huber_c, "a positive residual threshold in N")
        self.huber_c = huber_c
        super().__init__(forgetting=forgetting, residual_std=residual_std, initial_mass_kg=initial_mass_kg,
                         initial_mass_std_kg=initial_mass_std_kg, min_speed_mps=min_speed_mps,
                         min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake, gate_shifting=gate_shifting,
                         require_sign_agreement=require_sign_agreement, mass_bounds_kg=mass_bounds_kg)

    def huber_weight(self, residual: np.ndarray) -> np.ndarray:
        """ψ = 1 for |r| <= c, c/|r| beyond (paper eq. 16)."""
        return np.minimum(1.0, self.huber_c / np.maximum(np.abs(residual), 1e-300))
