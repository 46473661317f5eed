"""Per-truck reference implementations (filterpy-based and scalar loops) the batched estimators are tested against.

:mod:`~estimators.reference.filterpy_twins`: per-truck filterpy twins of the slope filters
:mod:`~estimators.reference.rls_loop`: scalar per-truck loops of the mass regressions
"""

from estimators.reference.filterpy_twins import IMMTwin, SlopeTwin
from estimators.reference.rls_loop import ScalarMFFRLS, ScalarMFFRLSOffset, ScalarRLSMultipleForgetting

__all__ = ["IMMTwin", "ScalarMFFRLS", "ScalarMFFRLSOffset", "ScalarRLSMultipleForgetting", "SlopeTwin"]
