"""Per-truck reference implementations (filterpy-based and scalar loops) the batched estimators are tested against.

:mod:`~estimators.reference.excitation_loop`: scalar per-truck loop of ``ExcitedMFFRLS``
:mod:`~estimators.reference.filterpy_twins`: per-truck filterpy twins of the slope filters
:mod:`~estimators.reference.joint_twin`: per-truck filterpy reference of ``JointEKF``
:mod:`~estimators.reference.rls_loop`: scalar per-truck loops of the mass regressions
:mod:`~estimators.reference.robust_loop`: scalar per-truck loop of ``ScaledMFFRLS``
:mod:`~estimators.reference.transient_loop`: scalar per-truck loop of ``ShiftMass``
"""

from estimators.reference.excitation_loop import ScalarExcitedMFFRLS
from estimators.reference.filterpy_twins import IMMTwin, SlopeTwin
from estimators.reference.joint_twin import JointTwin
from estimators.reference.rls_loop import ScalarMFFRLS, ScalarMFFRLSOffset, ScalarRLSMultipleForgetting
from estimators.reference.robust_loop import ScalarScaledMFFRLS
from estimators.reference.transient_loop import ScalarShiftMass

__all__ = [
    "IMMTwin", "JointTwin", "ScalarExcitedMFFRLS", "ScalarMFFRLS", "ScalarMFFRLSOffset", "ScalarRLSMultipleForgetting",
    "ScalarScaledMFFRLS", "ScalarShiftMass", "SlopeTwin",
]
