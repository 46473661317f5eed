"""EstimatorBank: many estimator variants stepped together over one fleet axis.

A variant is a :class:`VariantSpec` (name, registry kind, hyperparameter
overrides, mass source).  Estimators that need a mass (the dynamic slope
models) take it from the variant named by ``mass_source`` (default
``"mffrls"``), or from ``vehicle.mass_true_kg`` when ``mass_source`` is
``"true"`` (ablation).  Mass variants are stepped before the slope variants
that read them.

The quantities every variant derives from the frame (regression force,
differentiated wheel speed, the dynamic model's traction and lateral terms)
are computed once per step: the bank builds one
:class:`~estimators.features.FrameFeatures` per frame and hands it to every
variant.  The differentiated wheel speed needs the previous wheel speed; the
bank keeps it (``previous_speed_``) by the rule every slope filter and
``rls_mf`` applies to its own ``prev_speed_`` (NaN after a reset, the active
slots' wheel speed after each step), so all of them hold the same values
as long as the variants are reset and stepped only through the bank.

On the compiled path (:mod:`estimators.kernels`) the variants of one kernel
family are stepped in one call (:mod:`estimators.kernels.plan`); variants
without a kernel (plugins) run their own ``step`` as above.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from estimators.base import Estimator
from estimators.features import FrameFeatures, remember_wheel_speed
from estimators.frame import Frame, VehicleParams
from estimators.kernels import step_bank
from estimators.registry import REGISTRY, check_params, create

TRUE_MASS = "true"
DEFAULT_MASS_SOURCE = "mffrls"
_MASS_KINDS = {"mass", "mass+slope"}


@dataclass(frozen=True)
class VariantSpec:
    """One estimator variant: a name, a registry kind, overrides and its mass source."""

    name: str
    kind: str
    params: Mapping[str, object] = field(default_factory=dict)
    mass_source: str = DEFAULT_MASS_SOURCE

    @classmethod
    def from_dict(cls, table: Mapping[str, object], where: str = "[[estimators]]") -> "VariantSpec":
        """From an experiment table {name, kind, params?, mass_source?}; ValueError names bad keys."""
        allowed = {"name", "kind", "params", "mass_source"}
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {({k: table[k] for k in unknown})}; allowed: {sorted(allowed)}")
        for key in ("name", "kind"):
            if not isinstance(table.get(key), str) or not table[key]:
                raise ValueError(f"{where}: field {key!r} must be a non-empty string, got {table.get(key)!r}")
        params = table.get("params", {})
        if not isinstance(params, Mapping):
            raise ValueError(f"{where}: field 'params' must be a table, got {params!r}")
        return cls(table["name"], table["kind"], dict(params), str(table.get("mass_source", DEFAULT_MASS_SOURCE)))


def default_variants() -> list[VariantSpec]:
    """Every registered estimator with paper defaults, named after its kind."""
    return [VariantSpec(kind, kind) for kind in REGISTRY]


def validate_variants(specs: Sequence[VariantSpec], where: str = "[[estimators]]") -> None:
    """ValueError for duplicate names, unknown kinds/parameters, or a bad mass source."""
    names = [s.name for s in specs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"{where}: duplicate variant name(s) {duplicates}")
    kinds = {s.name: check_params(s.kind, dict(s.params)).quantity for s in specs}
    for s in specs:
        if not REGISTRY[s.kind][0].needs_mass or s.mass_source == TRUE_MASS:
            continue
        if s.mass_source not in kinds or kinds[s.mass_source] not in _MASS_KINDS:
            raise ValueError(f"{where}: variant {s.name!r} has mass_source={s.mass_source!r}, which is neither "
                             f"{TRUE_MASS!r} nor a mass variant among {sorted(n for n, q in kinds.items() if q in _MASS_KINDS)}")


class EstimatorBank:
    """Steps a list of variants over one fleet axis.

    Parameters
    ----------
    variants : sequence of VariantSpec or of dicts
        The variants (validated, see :func:`validate_variants`).

    Attributes
    ----------
    estimators_ : dict[str, Estimator]
        One estimator per variant name, in stepping order (mass variants first).
    previous_speed_ : ndarray (N,)
        Wheel speed of the previous step per slot (NaN after a reset), for the shared
        differentiated wheel speed.
    """

    def __init__(self, variants: Sequence[VariantSpec | Mapping[str, object]]):
        specs = [v if isinstance(v, VariantSpec) else VariantSpec.from_dict(v, f"[[estimators]] #{i + 1}")
                 for i, v in enumerate(variants)]
        validate_variants(specs)
        self.variants = tuple(specs)

    @classmethod
    def default(cls) -> "EstimatorBank":
        """A bank of :func:`default_variants`."""
        return cls(default_variants())

    def bind(self, vehicle: VehicleParams) -> "EstimatorBank":
        """Create and bind every estimator for the vehicle's N slots."""
        built = {s.name: create(s.kind, **s.params) for s in self.variants}
        order = sorted(self.variants, key=lambda s: built[s.name].quantity not in _MASS_KINDS)
        self.estimators_: dict[str, Estimator] = {s.name: built[s.name].bind(vehicle) for s in order}
        self._mass_source = {s.name: s.mass_source for s in self.variants}
        self.vehicle_ = vehicle
        self.previous_speed_ = np.full(vehicle.n_slots, np.nan)
        return self

    def reset(self, slots: np.ndarray) -> None:
        """Fresh state in ``slots`` for every estimator."""
        for est in self.estimators_.values():
            est.reset(slots)
        self.previous_speed_[slots] = np.nan

    def step(self, frame: Frame) -> dict[str, dict[str, np.ndarray]]:
        """One frame through every variant: {variant name: {output: (N,) array}}."""
        features = FrameFeatures(frame, self.vehicle_, self.previous_speed_)
        results = step_bank(self, frame, features)  # one kernel call per family; None on the numpy path
        if results is None:
            results = {}
            for name, est in self.estimators_.items():
                source = self._mass_source[name]
                mass = None
                if est.needs_mass:
                    mass = self.vehicle_.mass_true_kg if source == TRUE_MASS else results.get(source, {}).get("mass_kg")
                results[name] = est.step(frame, mass, features)
        remember_wheel_speed(self.previous_speed_, frame)
        return results
