"""Slope estimators: Gaussian filters on the kinematic and dynamic vehicle models, and their IMM.

A filter is composed of a vehicle model (:mod:`~estimators.slope.models`), a
filter algebra (:mod:`~estimators.slope.algebra`), a chi-square gate
(:mod:`~estimators.slope.gate`) and a divergence monitor
(:mod:`~estimators.slope.monitor`): :mod:`~estimators.slope.filters` for one
model, :mod:`~estimators.slope.imm` for the interacting pair.
"""

from estimators.slope.algebra import CUBATURE, LINEARISED, METHODS, Algebra
from estimators.slope.filters import CKFDynamic, CKFKinematic, DynamicSlopeFilter, EKFDynamic, EKFKinematic, SlopeFilter
from estimators.slope.gate import PAPER_GATE, ChiSquareGate
from estimators.slope.gaussian import NOISE_BASES, PAPER_MEASUREMENT_NOISE, PAPER_PROCESS_NOISE, GaussianSlopeEstimator
from estimators.slope.imm import IMMCKF, PAPER_TRANSITION
from estimators.slope.models import PAPER_COMPENSATOR_WEIGHT, AccelerationLaw, DynamicModel, KinematicModel
from estimators.slope.monitor import DEFAULT_RESET_AFTER_S, MAX_SLOPE_RAD, DivergenceMonitor

__all__ = [
    "CUBATURE",
    "DEFAULT_RESET_AFTER_S",
    "IMMCKF",
    "LINEARISED",
    "MAX_SLOPE_RAD",
    "METHODS",
    "NOISE_BASES",
    "PAPER_COMPENSATOR_WEIGHT",
    "PAPER_GATE",
    "PAPER_MEASUREMENT_NOISE",
    "PAPER_PROCESS_NOISE",
    "PAPER_TRANSITION",
    "AccelerationLaw",
    "Algebra",
    "CKFDynamic",
    "CKFKinematic",
    "ChiSquareGate",
    "DivergenceMonitor",
    "DynamicModel",
    "DynamicSlopeFilter",
    "EKFDynamic",
    "EKFKinematic",
    "GaussianSlopeEstimator",
    "KinematicModel",
    "SlopeFilter",
]
