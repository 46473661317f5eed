"""MFFRLS with an accelerometer offset: mass and force offset estimated jointly, y = m φ + c, batched over slots.

θ = [m, c], regressor u = [φ, 1]; an accelerometer offset b shifts φ by b,
so y gains c = −m b and b̂ = −ĉ / m̂ is estimated jointly instead of biasing
m̂ by about −m b / φ̄.  The estimator is least squares in information form
with **stabilised forgetting toward the prior** (after Kulhavý 1987, restricted
exponential forgetting): with J the information matrix for unit residual variance,
J₀ = diag(σ_e²/σ_m², σ_e²/σ_c²) the prior's (σ_c = m₀ σ_b), θ₀ = [m₀, 0]
and r = y − uᵀθ,

.. math::

    J_k = \\lambda J_{k-1} + (1-\\lambda) J_0 + w_k u_k u_k^T, \\qquad
    \\theta_k = \\theta_{k-1} + J_k^{-1}\\big[(1-\\lambda) J_0 (\\theta_0 - \\theta_{k-1})
                + w_k u_k r_k\\big],

the exact recursion of θ_k = J_k⁻¹ η_k with η_k = λη_{k−1} + (1−λ)J₀θ₀ + w_k u_k y_k, and the
sample weight

.. math::

    w_k = \\frac{\\lambda \\psi_k}{\\lambda + (1 - \\psi_k)\\, u_k^T J_{k-1}^{-1} u_k},

the weight for which the recursion with J₀ = 0 *is* the paper's MFFRLS
(ψ on the residual, the unweighted gain P u / (λ + uᵀ P u), P = J⁻¹; by
Sherman-Morrison).  Plain weighted least squares (w = ψ) would give an
outlier a full step r/φ while J is small.

Plain forgetting (J₀ = 0) lets the information about c decay whenever φ
hardly varies (cruising): J becomes singular and the split of y between
m φ and c drifts with the noise.  Forgetting toward J₀ keeps
J ≥ (1 − λᵏ) J₀, so without excitation the estimate relaxes to the prior
(c → 0) instead of drifting.

**Mass projection** onto ``mass_bounds_kg`` in the metric of J: when m̂
leaves the bounds it is clipped and c moves along J's conditional,
c ← c − (J_01/J_11)(m_clipped − m) (clipping m alone would leave a c that
explains the rest of y, an offset far beyond any sensor's).

**c is frozen until φ has varied**: m φ and c can only be told apart when
φ changes.  Until the accepted samples' φ have a spread (standard
deviation under the same forgetting, each sample weighted by its Huber
weight ψ so that outliers add none) of at least
``offset_min_spread_mps2`` over at least ``offset_min_samples`` samples,
the estimator reports the mass *given c = 0*,
m̂ + (J_01/J_00) ĉ (the Gaussian conditional, projected; variance σ_e²/J_00),
and offset 0; the joint recursion runs underneath all along, so when the
switch (latched per truck, ``offset_free_``) flips nothing is lost
(freezing the recursion itself, u = [φ, 0], would leave the mass learnt
with c held at 0 carrying the offset bias for a whole forgetting window).

The supervision is MFFRLS's (the sign gate, when on, uses y − ĉ) and the
Huber weight ψ = min(1, c_H / |r|).  Variances: Cov θ = σ_e² J⁻¹.
Its results on the default run: docs/findings/mass_rls.md.
"""

from __future__ import annotations

import math

import numpy as np

from estimators.base import require
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.kernels import step_alone
from estimators.mass.ffrls import MFFRLS


def _prior_information(owner: str, residual_std: float, initial_mass_std_kg: float, initial_mass_kg: float,
                       initial_offset_std_mps2: float) -> tuple[float, float]:
    """The prior information of θ and c for unit residual variance, (σ/σ_m)² and (σ/(m₀ σ_b))².

    Raises
    ------
    ValueError
        Either is not a finite positive number (the stds are too far apart); the message names all four.
    """
    try:
        information = ((residual_std / initial_mass_std_kg) ** 2,
                       (residual_std / (initial_mass_kg * initial_offset_std_mps2)) ** 2)
    except (OverflowError, ZeroDivisionError):
        information = (math.inf, math.inf)
    if not all(0.0 < value < math.inf for value in information):
        raise ValueError(f"{owner}: hyperparameters residual_std={residual_std!r}, "
                         f"initial_mass_std_kg={initial_mass_std_kg!r}, initial_mass_kg={initial_mass_kg!r} and "
                         f"initial_offset_std_mps2={initial_offset_std_mps2!r} give a prior information "
                         "(σ/σ_m)², (σ/(m₀ σ_b))² that is not a finite positive number")
    return information


class MFFRLSOffset(MFFRLS):
    """Huber-weighted least squares of mass and force offset jointly, y = m φ + c, with a prior on c.

    The information-form recursion with stabilised forgetting toward the prior,
    its sample weight, the projection and the frozen offset are stated in the
    module docstring.

    Parameters
    ----------
    initial_offset_std_mps2 : float
        Prior standard deviation σ_b of the accelerometer offset, m/s²
        (the runner's sensor model: bias N(0, 0.05 m/s²) plus mounting misalignment).
    offset_min_spread_mps2 : float
        Spread of φ needed before c is estimated, m/s².
    offset_min_samples : float
        Accepted samples (forgetting-weighted count) needed before c is estimated.
    **kwargs
        As :class:`MFFRLS`.

    Attributes
    ----------
    theta_ : ndarray (N,)
        Mass estimate m̂, kg.
    c_ : ndarray (N,)
        Force offset ĉ, N.
    J00_, J01_, J11_ : ndarray (N,)
        Information matrix entries for unit residual variance.
    phi_count_, phi_sum_, phi_sq_sum_ : ndarray (N,)
        Forgetting-weighted count, sum and sum of squares of the accepted φ.
    offset_free_ : ndarray of bool (N,)
        c is being estimated (φ has varied enough).
    """

    outputs = ("mass_kg", "mass_var_kg2", "offset_mps2", "updated", "gated")

    def __init__(self, forgetting: float = 0.9995, huber_c: float = 200.0, residual_std: float = 150.0,
                 initial_mass_kg: float = 20000.0, initial_mass_std_kg: float = 10000.0,
                 initial_offset_std_mps2: float = 0.1, min_speed_mps: float = 3.0,
                 min_excitation_mps2: float = 0.1, gate_brake: bool = True, gate_shifting: bool = True,
                 require_sign_agreement: bool = False, mass_bounds_kg=(2000.0, 80000.0),
                 offset_min_spread_mps2: float = 0.1, offset_min_samples: float = 100.0):
        owner = type(self).__name__
        require(initial_offset_std_mps2 > 0, owner, "initial_offset_std_mps2", initial_offset_std_mps2,
                "a positive number")
        require(offset_min_spread_mps2 >= 0, owner, "offset_min_spread_mps2", offset_min_spread_mps2,
                "a non-negative number")
        require(offset_min_samples >= 1, owner, "offset_min_samples", offset_min_samples, "a number >= 1")
        self.initial_offset_std_mps2 = initial_offset_std_mps2
        self.offset_min_spread_mps2 = offset_min_spread_mps2
        self.offset_min_samples = offset_min_samples
        super().__init__(forgetting=forgetting, huber_c=huber_c, residual_std=residual_std,
                         initial_mass_kg=initial_mass_kg, initial_mass_std_kg=initial_mass_std_kg,
                         min_speed_mps=min_speed_mps, min_excitation_mps2=min_excitation_mps2, gate_brake=gate_brake,
                         gate_shifting=gate_shifting, require_sign_agreement=require_sign_agreement,
                         mass_bounds_kg=mass_bounds_kg)
        self.prior_information_ = _prior_information(owner, residual_std, initial_mass_std_kg, initial_mass_kg,
                                                      initial_offset_std_mps2)

    def _allocate(self, n_slots: int) -> None:
        for name in ("theta_", "c_", "J00_", "J01_", "J11_", "phi_count_", "phi_sum_", "phi_sq_sum_"):
            setattr(self, name, np.empty(n_slots))
        self.offset_free_ = np.empty(n_slots, dtype=bool)

    def reset(self, slots: np.ndarray) -> None:
        self.theta_[slots] = self.initial_mass_kg
        self.J00_[slots], self.J11_[slots] = self.prior_information_
        for state in (self.c_, self.J01_, self.phi_count_, self.phi_sum_, self.phi_sq_sum_):
            state[slots] = 0.0
        self.offset_free_[slots] = False

    def _mass_force(self, y: np.ndarray) -> np.ndarray:
        return y - self.c_

    def _phi_spread_reached(self, phi: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, ...]:
        """Updated Huber-weighted (count, sum, sum of squares) of the accepted φ and whether c may
        now be estimated (an outlier, ψ ≈ 0, adds no spread)."""
        lam = self.forgetting
        count = lam * self.phi_count_ + psi
        total = lam * self.phi_sum_ + psi * phi
        squares = lam * self.phi_sq_sum_ + psi * phi * phi
        mean = total / count
        spread_ok = squares / count - mean * mean >= self.offset_min_spread_mps2**2
        return count, total, squares, self.offset_free_ | (spread_ok & (count >= self.offset_min_samples))

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        compiled = step_alone(self, frame, mass_kg, features)
        return compiled if compiled is not None else self._reference_step(frame, features)

    def _reference_step(self, frame: Frame, features: FrameFeatures | None) -> dict[str, np.ndarray]:
        """The numpy step (module docstring), the reference of the compiled one."""
        y, phi, present, accept = self._signals(frame, features)
        lam = self.forgetting
        prior_m, prior_c = self.prior_information_
        with np.errstate(invalid="ignore"):
            r = y - phi * self.theta_ - self.c_
            psi = self.huber_weight(r)
            count, total, squares, free = self._phi_spread_reached(phi, psi)
            det = self.J00_ * self.J11_ - self.J01_ * self.J01_
            s = (self.J11_ * phi * phi - 2.0 * self.J01_ * phi + self.J00_) / det     # uᵀ J⁻¹ u
            w = lam * psi / (lam + (1.0 - psi) * s)
            J00 = lam * self.J00_ + (1.0 - lam) * prior_m + w * phi * phi
            J01 = lam * self.J01_ + w * phi
            J11 = lam * self.J11_ + (1.0 - lam) * prior_c + w
            g0 = (1.0 - lam) * prior_m * (self.initial_mass_kg - self.theta_) + w * phi * r
            g1 = -(1.0 - lam) * prior_c * self.c_ + w * r
            det = J00 * J11 - J01 * J01
            theta = self.theta_ + (J11 * g0 - J01 * g1) / det
            c = self.c_ + (J00 * g1 - J01 * g0) / det
            # projection onto the mass bounds in the metric of J: c follows m along J's conditional
            projected = np.clip(theta, *self.mass_bounds_kg)
            c -= J01 / J11 * (projected - theta)
        for state, value in ((self.theta_, projected), (self.c_, c), (self.J00_, J00), (self.J01_, J01),
                             (self.J11_, J11), (self.phi_count_, count), (self.phi_sum_, total),
                             (self.phi_sq_sum_, squares), (self.offset_free_, free)):
            np.copyto(state, value, where=accept)
        # until φ has varied, report the mass given c = 0: m̂ + J_01 ĉ / J_00 (Gaussian conditional), projected
        frozen = ~self.offset_free_
        mass = np.clip(self.theta_ + frozen * (self.J01_ / self.J00_ * self.c_), *self.mass_bounds_kg)
        offset = np.where(frozen, 0.0, -self.c_ / self.theta_)
        return {
            "mass_kg": mass,
            "mass_var_kg2": self.residual_std**2 * np.where(frozen, 1.0 / self.J00_, self.J11_ / (
                self.J00_ * self.J11_ - self.J01_**2)),
            "offset_mps2": offset,
            "updated": accept,
            "gated": present & ~accept,
        }
