"""Mass estimators: forgetting-factor regressions of the longitudinal force balance, batched over slots.

:mod:`~estimators.mass.ffrls` (FFRLS, the paper's MFFRLS),
:mod:`~estimators.mass.offset` (MFFRLS with a jointly estimated accelerometer offset),
:mod:`~estimators.mass.rls_mf` (Vahidi et al.'s multiple forgetting of mass and grade),
all supervised by :mod:`~estimators.mass.supervision`.
"""

from estimators.mass.ffrls import FFRLS, MFFRLS
from estimators.mass.offset import MFFRLSOffset
from estimators.mass.rls_mf import RLSMultipleForgetting
from estimators.mass.supervision import MassSupervision

__all__ = ["FFRLS", "MFFRLS", "MFFRLSOffset", "MassSupervision", "RLSMultipleForgetting"]
