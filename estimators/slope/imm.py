"""The paper's IMM-CKF: a kinematic and a dynamic model composed with the cubature algebra, one gate, one monitor."""

from __future__ import annotations

import numpy as np

from estimators.base import require, require_pair
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.kernels import step_alone
from estimators.slope.algebra import CUBATURE
from estimators.slope.gate import PAPER_GATE
from estimators.slope.gaussian import PAPER_MEASUREMENT_NOISE, PAPER_PROCESS_NOISE, GaussianSlopeEstimator
from estimators.slope.models import (PAPER_COMPENSATOR_WEIGHT, AccelerationLaw, DynamicModel, KinematicModel,
                                     validated_compensator_weight)
from estimators.slope.monitor import DEFAULT_RESET_AFTER_S

#: Paper §5.1: Markov matrix p_ij (i → j) of the modes, model 0 kinematic, 1 dynamic, per step.
PAPER_TRANSITION = ((0.98, 0.02), (0.01, 0.99))


class IMMCKF(GaussianSlopeEstimator):
    """Interacting multiple models: a kinematic and a dynamic CKF (paper §4.3).

    With the row-stochastic Markov matrix p_ij (i → j) and mode probabilities μ:

    1. mixing: c̄_j = Σ_i p_ij μ_i, ω_ij = p_ij μ_i / c̄_j,
       x̄_j = Σ_i ω_ij x_i, P̄_j = Σ_i ω_ij [P_i + (x_i − x̄_j)(x_i − x̄_j)ᵀ];
    2. model-matched CKF from (x̄_j, P̄_j), likelihood Λ_j = N(ν_j; 0, S_j);
    3. μ_j ∝ c̄_j Λ_j (in the log domain);
    4. fusion: x = Σ μ_j x_j, P = Σ μ_j [P_j + (x − x_j)(x − x_j)ᵀ].

    The gate rejects a step only when it rejects it for every model, and then
    μ keeps its predicted value c̄; so does a step where the dynamic model fell
    back to the kinematic law (it carries no mode evidence).  The monitor
    re-initialises both models, each from its own law, and μ to its initial value.

    Both models predict the same z, and each model's slowly varying error
    (the kinematic model's v_y r_z, the dynamic model's torque and mass errors)
    enters h₂ like a slope change, so β absorbs it and μ says little about the
    road; what the IMM delivers is the fused slope without the kinematic turn
    bias (docs/findings/imm_modes.md).

    Parameters
    ----------
    transition : 2×2 nested sequence
        p_ij, rows sum to one; model 0 kinematic, 1 dynamic (paper [[0.98, 0.02], [0.01, 0.99]]).
    initial_mode_probabilities : (float, float)
        μ of a new truck.
    dynamic_process_noise : (float, float) or None
        Q of the dynamic model, read like ``process_noise`` (which is then the
        kinematic model's); None: the same Q for both (the paper's Q1 = Q2).
    compensator_weight
        As :class:`~estimators.slope.filters.DynamicSlopeFilter`.
    process_noise, measurement_noise, gate, initial_speed_var, initial_slope_std_rad, process_noise_basis, reset_after_s
        As :class:`~estimators.slope.gaussian.GaussianSlopeEstimator`.

    Attributes
    ----------
    state_ : ndarray (5, 2, N)
        Rows v, β, P00, P01, P11 of the per-model posterior (model 0 kinematic, 1 dynamic);
        views v_, b_, P00_, P01_, P11_ (2, N).
    mu_ : ndarray (2, N)
        Mode probabilities.
    models_ : (KinematicModel, DynamicModel)
        The two vehicle models, built at :meth:`bind`.
    gate_, monitor_
        As :class:`~estimators.slope.filters.SlopeFilter` (one clock per slot).
    """

    outputs = ("slope_rad", "slope_var_rad2", "p_kinematic", "p_dynamic", "updated", "gated", "reset")
    needs_mass = True
    algebra = CUBATURE

    def __init__(self, process_noise=PAPER_PROCESS_NOISE, measurement_noise=PAPER_MEASUREMENT_NOISE,
                 gate=PAPER_GATE, transition=PAPER_TRANSITION, initial_mode_probabilities=(0.5, 0.5),
                 compensator_weight: tuple[float, ...] | None = PAPER_COMPENSATOR_WEIGHT,
                 initial_speed_var: float = 1.0,
                 initial_slope_std_rad: float = 0.05, process_noise_basis: str = "step",
                 dynamic_process_noise=None, reset_after_s: float = DEFAULT_RESET_AFTER_S):
        super().__init__(process_noise=process_noise, measurement_noise=measurement_noise, gate=gate,
                         initial_speed_var=initial_speed_var, initial_slope_std_rad=initial_slope_std_rad,
                         process_noise_basis=process_noise_basis, reset_after_s=reset_after_s)
        owner = type(self).__name__
        self.compensator_weight = validated_compensator_weight(owner, compensator_weight)
        if dynamic_process_noise is not None:
            dynamic_process_noise = require_pair(owner, "dynamic_process_noise", dynamic_process_noise)
        self.dynamic_process_noise = dynamic_process_noise
        matrix = np.asarray(transition, dtype=float)
        require(matrix.shape == (2, 2) and np.all(matrix >= 0) and np.allclose(matrix.sum(axis=1), 1.0, atol=1e-12),
                owner, "transition", transition, "a 2x2 row-stochastic matrix")
        self.transition = tuple(tuple(row) for row in matrix.tolist())
        self.initial_mode_probabilities = require_pair(owner, "initial_mode_probabilities",
                                                       initial_mode_probabilities, positive=False)
        require(abs(sum(self.initial_mode_probabilities) - 1.0) < 1e-12, owner, "initial_mode_probabilities",
                initial_mode_probabilities, "two probabilities summing to one")
        self._p = matrix

    def _allocate(self, n_slots: int) -> None:
        self._allocate_gaussian((2, n_slots))
        self.mu_ = np.empty((2, n_slots))
        self.models_ = (KinematicModel(), DynamicModel(self.compensator_weight))

    def reset(self, slots: np.ndarray) -> None:
        self._reset_gaussian(slots)
        self.mu_[:, slots] = np.asarray(self.initial_mode_probabilities)[:, None]

    def _mix(self) -> tuple[np.ndarray, np.ndarray]:
        """Predicted mode probabilities c̄ (2, N) and the mixed initial conditions (5, 2, N).

        With two models ω_0j + ω_1j = 1, so with Δ = x_0 − x_1 (all five state rows)
        x_i − x̄_j = ±ω_{1−i,j} Δ and step 1 of the class docstring is, exactly,

        .. math::

            \\bar x_j = x_1 + \\omega_{0j} \\Delta, \\qquad
            \\bar P_j = P_1 + \\omega_{0j} (P_0 - P_1) + \\omega_{0j}\\omega_{1j} \\Delta_x \\Delta_x^T .
        """
        p, mu, x = self._p, self.mu_, self.state_
        from_kinematic = p[0][:, None] * mu[0]               # p_0j μ_0, (j, N)
        cbar = from_kinematic + p[1][:, None] * mu[1]
        w = from_kinematic / cbar                            # ω_0j
        delta = x[:, 0] - x[:, 1]
        mixed = x[:, 1:2] + w * delta[:, None]
        spread = w * (1.0 - w)
        dv, db = delta[0], delta[1]
        mixed[2] += spread * (dv * dv)
        mixed[3] += spread * (dv * db)
        mixed[4] += spread * (db * db)
        return cbar, mixed

    def _stacked_process_noise(self, dt: float) -> np.ndarray:
        """Q of both models as (model, 1) columns, (2, 2, 1): the models are filtered at once over a (2, N) stack."""
        per_model = [self.step_process_noise(dt), self.step_process_noise(dt, self.dynamic_process_noise)]
        return np.array(per_model).T[:, :, None]

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        mass = self._checked_mass(self.models_[1], mass_kg)
        compiled = step_alone(self, frame, mass, features)
        if compiled is not None:
            return compiled
        features = self._features(frame, features)
        z_speed, z_accel, present = self._measurements(features, self.v_[0])
        np.copyto(self.v_[1], self.v_[0], where=np.isnan(self.v_[1]))
        dt, R = frame.dt_s, self.measurement_noise
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            cbar, mixed = self._mix()
            laws = [model.law(features, mass, mixed[0, j], mixed[1, j], R) for j, model in enumerate(self.models_)]
            valid = present & laws[0][1] & laws[1][1]
            law = AccelerationLaw.stack([law for law, _ in laws])
            prior = self.algebra.predict(mixed, law, dt, self._stacked_process_noise(dt), out=self._prior)
            _, nis, loglik = self.algebra.update(prior, law, z_speed, z_accel, R, out=self._posterior)
            accept = valid & self.gate_.accepts(nis).any(axis=0)
            self._store(valid, accept)
            diverged = self._recover_diverged(valid, accept, dt, law, z_speed, z_accel)
            mu_kin = self._kinematic_probability(cbar, loglik, law.fallback, accept)
        np.copyto(self.mu_[0], mu_kin, where=valid)
        np.copyto(self.mu_[1], 1.0 - mu_kin, where=valid)
        self.mu_[:, diverged] = np.asarray(self.initial_mode_probabilities)[:, None]
        slope, slope_var = self.fused_slope()
        return {"slope_rad": slope, "slope_var_rad2": slope_var, "p_kinematic": self.mu_[0].copy(),
                "p_dynamic": self.mu_[1].copy(), "updated": accept, "gated": valid & ~accept, "reset": diverged}

    @staticmethod
    def _kinematic_probability(cbar: np.ndarray, loglik: np.ndarray, fallback: np.ndarray | None,
                               accept: np.ndarray) -> np.ndarray:
        """μ_kin = c̄_0 Λ_0 / (c̄_0 Λ_0 + c̄_1 Λ_1) in the log domain where ``accept``, else c̄_0.

        Where the dynamic model fell back to the kinematic law (``fallback``) the
        step says nothing about the mode: Λ_1 := Λ_0 there.
        """
        evidence = loglik[1] - loglik[0]
        if fallback is not None:
            evidence[fallback] = 0.0
        log_ratio = np.log(cbar[1]) - np.log(cbar[0]) + evidence
        return np.where(accept, 1.0 / (1.0 + np.exp(np.clip(log_ratio, -700.0, 700.0))), cbar[0])

    def fused_slope(self) -> tuple[np.ndarray, np.ndarray]:
        """Gaussian-mixture mean and variance of β over the two models.

        mean = μ_0 β_0 + μ_1 β_1, var = μ_0 P11_0 + μ_1 P11_1 + μ_0 μ_1 (β_0 − β_1)²
        (Σ_j μ_j [P11_j + (β_j − mean)²] with μ_0 + μ_1 = 1).
        """
        mu, b, P11 = self.mu_, self.b_, self.P11_
        spread = b[0] - b[1]
        return mu[0] * b[0] + mu[1] * b[1], mu[0] * P11[0] + mu[1] * P11[1] + mu[0] * mu[1] * (spread * spread)
