"""Mass estimators: forgetting-factor regressions of the longitudinal force balance, batched over slots.

:mod:`~estimators.mass.ffrls` (FFRLS, the paper's MFFRLS),
:mod:`~estimators.mass.offset` (MFFRLS with a jointly estimated accelerometer offset),
:mod:`~estimators.mass.robust` (both with a Huber threshold relative to a running MAD scale),
:mod:`~estimators.mass.excitation` (MFFRLS on high-pass filtered signals in well-excited windows),
:mod:`~estimators.mass.rls_mf` (Vahidi et al.'s multiple forgetting of mass and grade),
:mod:`~estimators.mass.transient` (differences across shifts and throttle steps, no accelerometer),
:mod:`~estimators.mass.map_grade` (MFFRLS with a grade map: CAN-only on the map's grade, or the offset against it),
all supervised by :mod:`~estimators.mass.supervision`.
"""

from estimators.mass.excitation import ExcitedMFFRLS
from estimators.mass.ffrls import FFRLS, MFFRLS
from estimators.mass.map_grade import MapGradeMFFRLS, MapOffsetMFFRLS
from estimators.mass.offset import MFFRLSOffset
from estimators.mass.rls_mf import RLSMultipleForgetting
from estimators.mass.robust import MAD_PER_SIGMA, ScaledMFFRLS, ScaledMFFRLSOffset
from estimators.mass.supervision import MassSupervision, validated_mass_bounds
from estimators.mass.transient import (ENGAGED, MIN_BLOCK_SAMPLES, NO_BLOCK, SHIFT, SHIFT_EDGE, ShiftMass,
                                      drivetrain_terms)

__all__ = [
    "ENGAGED", "FFRLS", "MAD_PER_SIGMA", "MFFRLS", "MIN_BLOCK_SAMPLES", "NO_BLOCK", "SHIFT", "SHIFT_EDGE",
    "ExcitedMFFRLS", "MFFRLSOffset", "MapGradeMFFRLS", "MapOffsetMFFRLS", "MassSupervision", "RLSMultipleForgetting",
    "ScaledMFFRLS", "ScaledMFFRLSOffset", "ShiftMass", "drivetrain_terms", "validated_mass_bounds",
]
