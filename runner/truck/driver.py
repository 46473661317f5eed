"""The driver's excitation: a desired speed that wanders like a real truck driver's.

SUMO's car-following (Krauss, imperfection 0) holds the desired speed
exactly, so without a driver model the only excitation of the estimators is
the road and the traffic.  A human driver (or an ACC with a speed band) lets
the speed wander about the target.  Here the relative deviation ε of the
desired speed is a second-order linear process driven by white noise,

.. math::

    \\ddot\\varepsilon + 2\\zeta\\omega\\dot\\varepsilon + \\omega^2 \\varepsilon
        = 2 \\sigma_\\varepsilon \\sqrt{\\zeta\\omega^3}\\; w(t), \\qquad \\omega = 2\\pi / T, \\quad \\zeta = 0.7,

whose stationary standard deviation is σ_ε (``speed_variation``) and whose
desired acceleration has standard deviation ≈ ω·σ_ε·v.  The runner multiplies
each truck's SUMO speed factor by 1 + ε every step
(``vehicle.setSpeedFactor``); the truck plant still limits what the truck can
do.  It is integrated with semi-implicit Euler (stable for ω·Δt < 1) from
counter-based normals (:mod:`runner.truck.noise`, channel 12), so a truck's
excitation depends only on the seed, its trip key and its sample count.

The default (σ_ε = 0.035, T = 40 s) was chosen so that the default fleet's
distribution of |v̇| comes close to that of the CARB Heavy Heavy-Duty Diesel
Truck schedule's 65-mph cruise mode (docs/findings/driver_excitation.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from runner.truck.noise import normals

#: Damping ratio of the deviation process.
DAMPING = 0.7
#: Largest relative deviation allowed in the configuration.
MAX_SPEED_VARIATION = 0.3
_CHANNEL = np.array([12], dtype=np.uint64)


@dataclass(frozen=True)
class DriverExcitation:
    """The ``[driver]`` table: how much and how fast the desired speed wanders.

    Attributes
    ----------
    speed_variation : float
        σ_ε, stationary standard deviation of the relative deviation, in [0, 0.3] (0: off).
    period_s : float
        T, natural period of the deviation, s (> 0).
    """

    speed_variation: float = 0.035
    period_s: float = 40.0

    def __post_init__(self) -> None:
        for name, ok, expected in (
                ("speed_variation", 0.0 <= self.speed_variation <= MAX_SPEED_VARIATION, f"in [0, {MAX_SPEED_VARIATION}]"),
                ("period_s", self.period_s > 0 and math.isfinite(self.period_s), "a finite number > 0")):
            if not ok:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be {expected}")

    @property
    def enabled(self) -> bool:
        """Whether the desired speed varies at all."""
        return self.speed_variation > 0.0


class DriverModel:
    """The deviation states of ``n_slots`` drivers.

    Attributes
    ----------
    deviation_, deviation_rate_ : ndarray (N,)
        ε and dε/dt (1/s) of each slot.
    """

    def __init__(self, n_slots: int, excitation: DriverExcitation):
        self.excitation = excitation
        self.deviation_ = np.zeros(n_slots)
        self.deviation_rate_ = np.zeros(n_slots)

    def assign(self, slots: np.ndarray) -> None:
        """A new trip starts on its target speed."""
        self.deviation_[slots] = 0.0
        self.deviation_rate_[slots] = 0.0

    def step(self, dt: float, active: np.ndarray, key: np.ndarray, sample: np.ndarray) -> np.ndarray:
        """Advance ε of the active slots by ``dt``; returns the speed-factor multipliers 1 + ε."""
        omega = 2.0 * math.pi / self.excitation.period_s
        sigma = self.excitation.speed_variation
        noise = normals(key, sample, _CHANNEL)[:, 0]
        forcing = sigma * math.sqrt(4.0 * DAMPING * omega**3 / dt) * noise
        rate = self.deviation_rate_ + dt * (forcing - 2.0 * DAMPING * omega * self.deviation_rate_
                                            - omega * omega * self.deviation_)
        np.copyto(self.deviation_rate_, rate, where=active)
        np.copyto(self.deviation_, self.deviation_ + dt * self.deviation_rate_, where=active)
        return 1.0 + self.deviation_
