"""Scalar per-truck loop of :class:`estimators.mass.robust.ScaledMFFRLS`, for the equality tests."""

from __future__ import annotations

import math

from estimators.reference.rls_loop import ScalarMFFRLS, regression_sample

#: MAD / σ of a zero-mean Gaussian.
MAD_PER_SIGMA = 0.6744897501960817


class ScalarScaledMFFRLS(ScalarMFFRLS):
    """One truck's MFFRLS whose Huber threshold is huber_k × (running median of |r|) / 0.6745."""

    def __init__(self, params: dict):
        super().__init__(params, huber_c=None)
        self.mad = params["initial_scale_N"] * MAD_PER_SIGMA

    def step(self, frame, i: int, veh: dict) -> bool:
        y, phi = regression_sample(frame, i, veh)
        residual = float(y - phi * self.theta)
        self.c = self.p["huber_k"] * self.mad / MAD_PER_SIGMA
        accepted = super().step(frame, i, veh)
        if accepted:
            gamma = 1.0 - self.p["scale_forgetting"]
            self.mad *= math.exp(gamma * ((abs(residual) > self.mad) - (abs(residual) < self.mad)))
        return accepted
