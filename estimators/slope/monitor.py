"""Divergence monitor of the slope filters: re-initialise a filter that rejects every measurement.

A gate that rejects a measurement keeps the prediction, and nothing
guarantees that the filter ever accepts one again.  When the model's law
jumps (the dynamic model's drive F_t/m̂ when the mass source leaves a wrong
value in seconds), the a_x innovation leaves the gate, the prediction
integrates the wrong law, the speed innovation grows like t² while S₀₀ grows
only like Q₀₀·t, so NIS → ∞ and every later measurement fails the upper
bound; once P₀₀ has exploded, NIS → 0 and the lower bound rejects them.

So a slot whose present, usable measurements have all been rejected for
``reset_after_s`` is re-initialised from the current measurement,

.. math::

    \\hat v = v_w, \\qquad
    \\hat\\beta = \\operatorname{clip}\\big(\\alpha^{-1}(v_w, a_x), \\pm\\beta_{max}\\big), \\qquad
    P = \\operatorname{diag}(\\sigma^2_{v,0}, \\sigma^2_{\\beta,0}),

(``AccelerationLaw.slope_for``: the slope at which this step's law predicts
the measured a_x; β_max = :data:`MAX_SLOPE_RAD`).  Steps without a usable
measurement neither extend nor end a run of rejections.  The gate keeps the
paper's semantics; the default 3 s is well above the rejection runs of a
healthy filter, so in healthy operation the monitor never fires
(docs/findings/slope_filters.md).
"""

from __future__ import annotations

import numpy as np

from estimators.slope.models import AccelerationLaw

#: Largest slope a re-initialised filter starts from, rad (20°, a 36 % grade: steeper than any truck road).
MAX_SLOPE_RAD = 0.35
#: Consecutive time of rejected measurements after which the monitor re-initialises a slot, s.
DEFAULT_RESET_AFTER_S = 3.0
#: Slack of the comparison of the summed step times with ``reset_after_s``, s.
_TIME_TOLERANCE_S = 1e-9


class DivergenceMonitor:
    """Clock of consecutive rejections per slot, and the re-initialisation of the slots that diverged.

    Parameters
    ----------
    reset_after_s : float
        Consecutive time of rejected measurements after which a slot is re-initialised, s (inf: never).

    Attributes
    ----------
    rejected_s_ : ndarray (N,)
        Time summed over the steps that rejected a measurement since the last accepted one, s.
    """

    def __init__(self, reset_after_s: float):
        self.reset_after_s = reset_after_s

    @property
    def threshold_s(self) -> float:
        """The clock value at which a slot is re-initialised: ``reset_after_s`` less a 1 ns slack, s."""
        return self.reset_after_s - _TIME_TOLERANCE_S

    def allocate(self, n_slots: int) -> None:
        """Create the clock of ``n_slots`` slots (reset them before use)."""
        self.rejected_s_ = np.empty(n_slots)

    def reset(self, slots: np.ndarray) -> None:
        """Start the clock of ``slots`` from zero (new trucks)."""
        self.rejected_s_[slots] = 0.0

    def diverged(self, valid: np.ndarray, accept: np.ndarray, dt: float) -> np.ndarray:
        """The (N,) mask of slots whose measurements have now been rejected for ``reset_after_s``.

        A step with a usable measurement (``valid``) that was not accepted adds
        Δt; an accepted one zeroes the clock; a diverged slot starts again from zero.
        """
        self.rejected_s_[accept] = 0.0
        self.rejected_s_[valid & ~accept] += dt
        diverged = self.rejected_s_ >= self.threshold_s
        self.rejected_s_[diverged] = 0.0
        return diverged

    @staticmethod
    def reinitialise(state: np.ndarray, diverged: np.ndarray, law: AccelerationLaw, z_speed: np.ndarray,
                     z_accel: np.ndarray, prior_variances: tuple[float, float]) -> None:
        """In the ``diverged`` slots of ``state`` (rows v, β, P00, P01, P11): v = v_w, β = the law's slope
        for a_x (within ±MAX_SLOPE_RAD), P = diag(``prior_variances``) (m²/s², rad²)."""
        if not diverged.any():
            return
        shape = state.shape[1:]
        speed_var, slope_var = prior_variances
        rows = (z_speed, law.slope_for(z_speed, z_accel, MAX_SLOPE_RAD), speed_var, 0.0, slope_var)
        for row, value in zip(state, rows):
            np.copyto(row, np.broadcast_to(value, shape), where=diverged)
