"""The batched estimator interface shared by every mass and slope estimator.

An estimator holds state for a fleet axis of N slots.  Its life cycle is::

    est = create("mffrls")            # hyperparameters in __init__, validated
    est.bind(vehicle)                 # allocate learned state for vehicle.n_slots
    est.reset(slots)                  # fresh state when new trucks enter slots
    out = est.step(frame, mass_kg)    # one step for all slots -> dict of (N,) arrays

``step`` also takes the step's :class:`~estimators.features.FrameFeatures`
(``features=``): the bank computes them once for all its variants; an
estimator stepped on its own computes its own with the same functions.

Learned state carries a trailing underscore (``theta_``, ``P00_``, ``mu_`` ...).

Output vocabulary
-----------------
``step`` returns a dict whose keys are the class's ``outputs``, drawn from:

========================  ==================================================
``mass_kg``               mass estimate, kg
``mass_var_kg2``          its variance, kg²
``slope_rad``             road slope angle β, rad (positive uphill)
``slope_var_rad2``        its variance, rad²
``p_kinematic``           IMM probability of the kinematic model
``p_dynamic``             IMM probability of the dynamic model
``offset_mps2``           accelerometer offset estimate, m/s²
``offset_var_m2ps4``      its variance, (m/s²)²
``updated``               bool: a measurement update was applied this step
``gated``                 bool: a present measurement was rejected (mass
                          supervision or chi-square innovation gate)
``reset``                 bool: the slope filter's divergence monitor
                          re-initialised it from this step's measurement
``lateral_assumed``       bool: the step's model took the turning terms
                          (v_y r_z, cornering drag) as zero for want of yaw
                          rate, steering angle or lateral constants
``mass_withheld``         bool: the estimator's report rule withheld the mass
                          estimate and its variance (NaN): the information
                          gathered does not support it
``slope_withheld``        bool: the same for the slope estimate
``offset_withheld``       bool: the same for the offset estimate
========================  ==================================================

Every array has shape (N,) and is a **fresh array** (a copy of the state),
so callers may keep it.  A slot that is inactive, or whose inputs are NaN,
is neither predicted nor updated: its state is kept, ``updated`` and
``gated`` are False, and the estimates report the kept state.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar, Self
from collections.abc import Mapping, Set

import numpy as np

from estimators.frame import Frame, VehicleParams
from estimators.vehicle_dynamics import GRAVITY  # noqa: F401  (re-exported: the estimators' standard gravity)

if TYPE_CHECKING:  # features.py builds on this module
    from estimators.features import FrameFeatures

#: Every output name an estimator may return, with its meaning.
OUTPUT_KEYS: dict[str, str] = {
    "mass_kg": "mass estimate, kg",
    "mass_var_kg2": "variance of the mass estimate, kg²",
    "slope_rad": "road slope angle, rad, positive uphill",
    "slope_var_rad2": "variance of the slope estimate, rad²",
    "p_kinematic": "IMM probability of the kinematic model",
    "p_dynamic": "IMM probability of the dynamic model",
    "offset_mps2": "accelerometer offset estimate, m/s²",
    "offset_var_m2ps4": "variance of the accelerometer offset estimate, (m/s²)²",
    "updated": "a measurement update was applied this step",
    "gated": "a present measurement was rejected by supervision or chi-square gating",
    "reset": "the divergence monitor re-initialised the slope filter from this step's measurement",
    "lateral_assumed": "the step's model took the turning terms as zero (no yaw rate, steering or lateral constants)",
    "mass_withheld": "the report rule withheld the mass estimate and its variance (NaN): too little information",
    "slope_withheld": "the report rule withheld the slope estimate and its variance (NaN): too little information",
    "offset_withheld": "the report rule withheld the offset estimate and its variance (NaN): too little information",
}
#: Each quantity's estimate outputs: NaN where the frame signals give that quantity no support (``requires``).
QUANTITY_OUTPUTS: dict[str, tuple[str, ...]] = {"mass": ("mass_kg", "mass_var_kg2"),
                                                "slope": ("slope_rad", "slope_var_rad2")}
#: The signals every truck's CAN bus carries that the torque balance needs (a kind's ``requires``).
TORQUE_BALANCE_SIGNALS = ("engine_torque_Nm", "gear_ratio", "wheel_speed_mps")
#: The outputs that are bool arrays (the others are float64).
FLAG_OUTPUTS = ("updated", "gated", "reset", "lateral_assumed", "mass_withheld", "slope_withheld", "offset_withheld")
#: Each ``<quantity>_withheld`` flag and the outputs it declares NaN by design on the steps it is set.
WITHHELD_OUTPUTS: dict[str, tuple[str, ...]] = {"mass_withheld": ("mass_kg", "mass_var_kg2"),
                                                "slope_withheld": ("slope_rad", "slope_var_rad2"),
                                                "offset_withheld": ("offset_mps2", "offset_var_m2ps4")}


class Estimator(ABC):
    """A batched estimator over N slots.

    Subclasses declare ``quantity`` and ``outputs``, take their
    hyperparameters as keyword arguments of ``__init__`` (validated there) and
    implement :meth:`_allocate`, :meth:`reset` and :meth:`step`.
    """

    #: "mass", "slope" or "mass+slope".
    quantity: ClassVar[str]
    #: Names of the arrays :meth:`step` returns (keys of :data:`OUTPUT_KEYS`).
    outputs: ClassVar[tuple[str, ...]]
    #: True when :meth:`step` needs ``mass_kg`` (the dynamic slope models).
    needs_mass: ClassVar[bool] = False
    #: Named hyperparameter sets of this class, {preset: {hyperparameter: value}}
    #: (the built-in kinds' presets live in :mod:`estimators.presets`).
    presets: ClassVar[Mapping[str, Mapping[str, object]]] = {}
    #: Quantity -> the frame signals (:data:`estimators.frame.SIGNALS`) its estimate needs, all of them;
    #: a log without one of them gives that quantity no support (:func:`supported_quantities`).
    #: Empty: not declared (every quantity counts as supported).
    requires: ClassVar[Mapping[str, tuple[str, ...]]] = {}

    vehicle_: VehicleParams

    @classmethod
    def hyperparameter_names(cls) -> tuple[str, ...]:
        """Names of the keyword arguments of ``__init__``."""
        params = inspect.signature(cls.__init__).parameters
        return tuple(name for name in params if name != "self")

    def get_params(self) -> dict[str, object]:
        """Hyperparameters as given to ``__init__``."""
        return {name: getattr(self, name) for name in self.hyperparameter_names()}

    def bind(self, vehicle: VehicleParams) -> Self:
        """Allocate learned state for the ``vehicle.n_slots`` slots (all reset)."""
        self.vehicle_ = vehicle
        self._allocate(vehicle.n_slots)
        self.reset(np.arange(vehicle.n_slots))
        return self

    @abstractmethod
    def _allocate(self, n_slots: int) -> None:
        """Create the learned-state arrays of shape (n_slots,)."""

    @abstractmethod
    def reset(self, slots: np.ndarray) -> None:
        """Give ``slots`` fresh state (new trucks)."""

    def start_trip(self, slots: np.ndarray) -> None:
        """The trucks in ``slots`` start another trip (new load, same truck).

        By default a fresh start (:meth:`reset`); an estimator that learns a
        per-truck calibration over trips keeps it here and resets only its
        per-trip state (the mass).
        """
        self.reset(slots)

    @abstractmethod
    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        """Process one frame; return the arrays named in ``outputs``.

        ``features`` are the frame's shared inputs when a caller (the bank)
        computed them for ``frame`` and this estimator's vehicle; None: the
        estimator computes them itself.
        """

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"


def supported_quantities(cls: type[Estimator], signals: Set[str]) -> dict[str, tuple[str, ...]]:
    """Quantity of ``cls`` -> the signals it needs that are not in ``signals`` (empty: supported)."""
    return {quantity: tuple(s for s in cls.requires.get(quantity, ()) if s not in signals)
            for quantity in cls.quantity.split("+")}


def require(condition: bool, owner: str, name: str, value: object, expected: str) -> None:
    """Raise ``ValueError`` naming the hyperparameter when ``condition`` fails."""
    if not condition:
        raise ValueError(f"{owner}: hyperparameter {name}={value!r} is invalid; expected {expected}")


def require_pair(owner: str, name: str, value: object, positive: bool = True) -> tuple[float, float]:
    """Validate a pair of non-negative (or positive) floats and return it as a tuple."""
    try:
        pair = tuple(float(x) for x in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        pair = ()
    ok = len(pair) == 2 and all(np.isfinite(pair)) and all((x > 0) if positive else (x >= 0) for x in pair)
    require(ok, owner, name, value, "two finite " + ("positive" if positive else "non-negative") + " numbers")
    return pair  # type: ignore[return-value]


def all_finite(*arrays: np.ndarray) -> np.ndarray:
    """Elementwise: every array is finite at that slot."""
    ok = np.isfinite(arrays[0])
    for a in arrays[1:]:
        ok &= np.isfinite(a)
    return ok
