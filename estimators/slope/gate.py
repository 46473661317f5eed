"""Chi-square innovation gate of the slope filters.

The paper (Liu 2025 §5.1) gives two quantiles of the χ² distribution,
M1 = 0.02 and M2 = 4.605: the 1 % and 90 % quantiles of χ² with 2 degrees
of freedom, the distribution of the normalised innovation squared

.. math::

    \\text{NIS} = \\nu^T S^{-1} \\nu

of the 2-dimensional z = [v_w, a_x].  The paper does not spell out the rule;
here a measurement update is applied only when M1 <= NIS <= M2
(``(0, inf)`` disables the gate).  A gated step keeps the prediction, so P
grows by Q and a persistent change is accepted again after a few steps.

In the IMM a measurement is rejected only when *every* model gates it (a
noise burst); a measurement that only one model finds inconsistent is
exactly what the mode likelihoods are for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators.base import require

#: Paper §5.1: the χ² quantiles (M1, M2) that bound the NIS of an accepted measurement.
PAPER_GATE = (0.02, 4.605)


@dataclass(frozen=True)
class ChiSquareGate:
    """Accept a measurement when ``lower`` <= NIS <= ``upper`` (dimensionless NIS bounds)."""

    lower: float
    upper: float

    @classmethod
    def from_hyperparameter(cls, owner: str, gate) -> ChiSquareGate:
        """The gate of an estimator's ``gate=(lower, upper)``; ValueError naming ``owner`` unless 0 <= lower < upper."""
        try:
            lower, upper = (float(bound) for bound in gate)
        except (TypeError, ValueError):
            lower, upper = np.nan, np.nan
        require(0.0 <= lower < upper, owner, "gate", gate, "(lower, upper) NIS bounds with 0 <= lower < upper")
        return cls(lower, upper)

    def accepts(self, nis: np.ndarray) -> np.ndarray:
        """Boolean mask, same shape as ``nis``: the NIS lies within the bounds (NaN: rejected)."""
        return (nis >= self.lower) & (nis <= self.upper)
