"""When a mass estimator may use a sample, and the checks of the hyperparameters the regressions share.

A present sample (active slot, all inputs finite) is *gated* -- not used --
while the brake is applied (``gate_brake``), during a gear shift
(``gate_shifting``), below ``min_speed_mps``, when the excitation |φ| is
below ``min_excitation_mps2``, or (``require_sign_agreement``) when the
force and the excitation have opposite signs.

The sign gate follows from the model: with m > 0, y = m φ says that y and φ
share their sign, so a sample with y φ <= 0 is explained by no positive
mass (an accelerometer offset, pitch or an unmodelled force at small |φ|).
It is off by default because the samples it drops are not a random subset:
with an offset b, the coasting samples whose measured φ has crossed zero are
dropped and those that have not are kept, a truncation that biases the
estimate.  The guard on by default is instead the projection of m̂ onto
``mass_bounds_kg`` after every update (a standard safeguard of adaptive
laws).  Their effect on the default run: docs/findings/mass_rls.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators.base import require, require_pair
from estimators.features import FrameFeatures


@dataclass(frozen=True)
class MassSupervision:
    """When a mass estimator may use a sample.

    Parameters
    ----------
    min_speed_mps : float
        No update below this wheel speed, m/s.
    min_excitation_mps2 : float
        No update while |φ| (for the regressions on φ) is below this, m/s².
    gate_brake, gate_shifting : bool
        No update while braking / while a gear shift interrupts traction.
    require_sign_agreement : bool
        No update when the force and the excitation have opposite signs
        (force · excitation <= 0): no positive mass explains such a sample.
    """

    min_speed_mps: float = 3.0
    min_excitation_mps2: float = 0.1
    gate_brake: bool = True
    gate_shifting: bool = True
    require_sign_agreement: bool = False

    def accept(self, features: FrameFeatures, excitation: np.ndarray, force: np.ndarray | None = None) -> np.ndarray:
        """Boolean (N,) mask of samples the supervision lets through (``force`` for the sign gate).

        The speed, brake and shift gates are the frame's :meth:`FrameFeatures.motion_gate`
        (shared by the variants with the same thresholds).
        """
        ok = features.motion_gate(self.min_speed_mps, self.gate_brake, self.gate_shifting) & (
            np.abs(excitation) >= self.min_excitation_mps2)
        if self.require_sign_agreement:
            ok &= force * excitation > 0.0
        return ok


def validate_forgetting(owner: str, name: str, forgetting: float) -> None:
    """ValueError naming ``owner`` and the hyperparameter ``name`` unless the forgetting factor is in (0.9, 1]."""
    require(0.9 < forgetting <= 1.0, owner, name, forgetting, "0.9 < λ <= 1 (paper)")


def validate_regression(owner: str, *, forgetting: float, residual_std: float, initial_mass_kg: float,
                        initial_mass_std_kg: float, min_speed_mps: float, min_excitation_mps2: float,
                        forgetting_name: str = "forgetting") -> None:
    """ValueError naming ``owner`` and the hyperparameter when one of these is out of range.

    ``forgetting_name`` is the name the estimator gives its mass forgetting factor (the message names it).
    """
    validate_forgetting(owner, forgetting_name, forgetting)
    require(residual_std > 0, owner, "residual_std", residual_std, "a positive number")
    require(initial_mass_kg > 0, owner, "initial_mass_kg", initial_mass_kg, "a positive mass")
    require(initial_mass_std_kg > 0, owner, "initial_mass_std_kg", initial_mass_std_kg, "a positive number")
    require(min_speed_mps >= 0, owner, "min_speed_mps", min_speed_mps, "a non-negative speed")
    require(min_excitation_mps2 >= 0, owner, "min_excitation_mps2", min_excitation_mps2, "a non-negative number")


def validated_mass_bounds(owner: str, mass_bounds_kg, initial_mass_kg: float) -> tuple[float, float]:
    """``mass_bounds_kg`` as a (lower, upper) pair around the initial mass, kg."""
    bounds = require_pair(owner, "mass_bounds_kg", mass_bounds_kg)
    require(bounds[0] < initial_mass_kg < bounds[1], owner, "mass_bounds_kg", mass_bounds_kg,
            f"(lower, upper) with lower < initial_mass_kg={initial_mass_kg} < upper")
    return bounds
