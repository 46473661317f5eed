"""Slope filters with the grade map as a prior: after each step, the map's slope as a measurement of β.

The frame's ``map_grade_rad`` β_m with its stated standard deviation σ_m
(``map_grade_std_rad``) updates the state x = [v, β] after the filter's own
step, as a scalar measurement of β with variance

.. math::

    R_m = \\sigma_m^2 \\max\\!\\Big(1, \\frac{L_c}{v\\,\\Delta t}\\Big),

inflated by the number of steps in which the truck crosses the map's
correlation length L_c (``map_correlation_m``, its segment length): the map
has one error per segment, so the n ≈ L_c / (v Δt) steps over a segment
together carry the information of one reading of variance σ_m², not n
independent ones.  With S = P_ββ + R_m and ν = β_m − β̂,

.. math::

    \\hat v \\mathrel{+}= \\frac{P_{v\\beta}}{S}\\nu, \\quad
    \\hat\\beta \\mathrel{+}= \\frac{P_{\\beta\\beta}}{S}\\nu, \\quad
    P \\mathrel{-}= \\frac{1}{S}\\begin{bmatrix}P_{v\\beta}^2 & P_{v\\beta}P_{\\beta\\beta} \\\\
                                          P_{v\\beta}P_{\\beta\\beta} & P_{\\beta\\beta}^2\\end{bmatrix},

on every active slot with a finite map reading and wheel speed (each model of
the IMM alike; its mode probabilities are left as they are).  A slot the
filter did not predict this step (its inputs missing, e.g. a CAN-only truck
without the dynamic model's inputs; seen as P_ββ unchanged by the filter's
step) first gets the grade's random-walk prediction P_ββ += q_β,k, so that
the map's information does not pile up over segments whose grades differ.
Off the map the filters are those of :mod:`estimators.slope.filters` and
:mod:`estimators.slope.imm`.
"""

from __future__ import annotations

import numpy as np

from estimators.base import require
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.slope.filters import CKFDynamic, CKFKinematic
from estimators.slope.gate import PAPER_GATE
from estimators.slope.gaussian import PAPER_MEASUREMENT_NOISE, PAPER_PROCESS_NOISE
from estimators.slope.imm import IMMCKF, PAPER_TRANSITION
from estimators.slope.models import PAPER_COMPENSATOR_WEIGHT
from estimators.slope.monitor import DEFAULT_RESET_AFTER_S

#: Default correlation length of a grade map's error: its default segment length, m.
MAP_CORRELATION_M = 50.0


def map_update(state: np.ndarray, frame: Frame, correlation_m: float, idle_grade_noise: np.ndarray) -> None:
    """The map's update of ``state`` (rows v, β, P00, P01, P11; (5, N) or (5, M, N)) in place (module docstring).

    ``idle_grade_noise`` (shaped as P11) is q_β,k where the filter did not predict this step, else 0.
    """
    np.add(state[4], idle_grade_noise, out=state[4], where=frame.active & np.isfinite(frame.map_grade_rad))
    with np.errstate(invalid="ignore", divide="ignore"):
        spans = np.maximum(1.0, correlation_m / (frame.wheel_speed_mps * frame.dt_s))
        noise = frame.map_grade_std_rad**2 * spans
        use = frame.active & np.isfinite(frame.map_grade_rad) & np.isfinite(noise)
        v, b, P00, P01, P11 = state
        S = P11 + noise
        innovation = frame.map_grade_rad - b
        updated = (v + P01 / S * innovation, b + P11 / S * innovation, P00 - P01 * P01 / S,
                   P01 - P01 * P11 / S, P11 - P11 * P11 / S)
    for row, value in zip(state, updated):
        np.copyto(row, value, where=use)


def _checked_correlation(owner: str, map_correlation_m: float) -> float:
    require(map_correlation_m > 0, owner, "map_correlation_m", map_correlation_m, "a length > 0 m")
    return map_correlation_m


def idle_noise(before: np.ndarray, after: np.ndarray, grade_noise) -> np.ndarray:
    """q_β,k where the filter's step left P_ββ as it was (``before`` == ``after``), else 0 (module docstring)."""
    return np.where(before == after, np.asarray(grade_noise, dtype=float), 0.0)


class _SingleModelMapPrior:
    """The step of a single-model filter with the map's update after it (mixed in before the filter class)."""

    map_correlation_m: float

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        before = self.state_[4].copy()
        out = super().step(frame, mass_kg, features)
        q_b = self.step_process_noise(frame.dt_s)[1]
        map_update(self.state_, frame, self.map_correlation_m, idle_noise(before, self.state_[4], q_b))
        return {**out, "slope_rad": self.b_.copy(), "slope_var_rad2": self.P11_.copy()}


class MapCKFKinematic(_SingleModelMapPrior, CKFKinematic):
    """:class:`~estimators.slope.filters.CKFKinematic` with the grade map as a prior (module docstring).

    Parameters
    ----------
    map_correlation_m : float
        L_c, m.
    process_noise, measurement_noise, gate, initial_speed_var, initial_slope_std_rad, process_noise_basis, reset_after_s
        As :class:`~estimators.slope.gaussian.GaussianSlopeEstimator`.
    """

    def __init__(self, process_noise=PAPER_PROCESS_NOISE, measurement_noise=PAPER_MEASUREMENT_NOISE,
                 gate=PAPER_GATE, initial_speed_var: float = 1.0, initial_slope_std_rad: float = 0.05,
                 process_noise_basis: str = "step", reset_after_s: float = DEFAULT_RESET_AFTER_S,
                 map_correlation_m: float = MAP_CORRELATION_M):
        self.map_correlation_m = _checked_correlation(type(self).__name__, map_correlation_m)
        super().__init__(process_noise=process_noise, measurement_noise=measurement_noise, gate=gate,
                         initial_speed_var=initial_speed_var, initial_slope_std_rad=initial_slope_std_rad,
                         process_noise_basis=process_noise_basis, reset_after_s=reset_after_s)


class MapCKFDynamic(_SingleModelMapPrior, CKFDynamic):
    """:class:`~estimators.slope.filters.CKFDynamic` with the grade map as a prior (module docstring).

    Parameters
    ----------
    map_correlation_m : float
        L_c, m.
    process_noise, measurement_noise, gate, compensator_weight, initial_speed_var, initial_slope_std_rad, \
process_noise_basis, reset_after_s
        As :class:`~estimators.slope.filters.DynamicSlopeFilter`.
    """

    def __init__(self, process_noise=PAPER_PROCESS_NOISE, measurement_noise=PAPER_MEASUREMENT_NOISE,
                 gate=PAPER_GATE, compensator_weight=PAPER_COMPENSATOR_WEIGHT, initial_speed_var: float = 1.0,
                 initial_slope_std_rad: float = 0.05, process_noise_basis: str = "step",
                 reset_after_s: float = DEFAULT_RESET_AFTER_S, map_correlation_m: float = MAP_CORRELATION_M):
        self.map_correlation_m = _checked_correlation(type(self).__name__, map_correlation_m)
        super().__init__(process_noise=process_noise, measurement_noise=measurement_noise, gate=gate,
                         compensator_weight=compensator_weight, initial_speed_var=initial_speed_var,
                         initial_slope_std_rad=initial_slope_std_rad, process_noise_basis=process_noise_basis,
                         reset_after_s=reset_after_s)


class MapIMMCKF(IMMCKF):
    """:class:`~estimators.slope.imm.IMMCKF` with the grade map as a prior on each model (module docstring).

    Parameters
    ----------
    map_correlation_m : float
        L_c, m.
    process_noise, measurement_noise, gate, transition, initial_mode_probabilities, compensator_weight, \
initial_speed_var, initial_slope_std_rad, process_noise_basis, dynamic_process_noise, reset_after_s
        As :class:`~estimators.slope.imm.IMMCKF`.
    """

    def __init__(self, process_noise=PAPER_PROCESS_NOISE, measurement_noise=PAPER_MEASUREMENT_NOISE,
                 gate=PAPER_GATE, transition=PAPER_TRANSITION, initial_mode_probabilities=(0.5, 0.5),
                 compensator_weight=PAPER_COMPENSATOR_WEIGHT, initial_speed_var: float = 1.0,
                 initial_slope_std_rad: float = 0.05, process_noise_basis: str = "step",
                 dynamic_process_noise=None, reset_after_s: float = DEFAULT_RESET_AFTER_S,
                 map_correlation_m: float = MAP_CORRELATION_M):
        self.map_correlation_m = _checked_correlation(type(self).__name__, map_correlation_m)
        super().__init__(process_noise=process_noise, measurement_noise=measurement_noise, gate=gate,
                         transition=transition, initial_mode_probabilities=initial_mode_probabilities,
                         compensator_weight=compensator_weight, initial_speed_var=initial_speed_var,
                         initial_slope_std_rad=initial_slope_std_rad, process_noise_basis=process_noise_basis,
                         dynamic_process_noise=dynamic_process_noise, reset_after_s=reset_after_s)

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        before = self.state_[4].copy()
        out = super().step(frame, mass_kg, features)
        per_model = [self.step_process_noise(frame.dt_s)[1],
                     self.step_process_noise(frame.dt_s, self.dynamic_process_noise)[1]]
        q_b = np.asarray(per_model)[:, None] * np.ones_like(before)
        map_update(self.state_, frame, self.map_correlation_m, idle_noise(before, self.state_[4], q_b))
        slope, slope_var = self.fused_slope()
        return {**out, "slope_rad": slope, "slope_var_rad2": slope_var}
