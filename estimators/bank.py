"""EstimatorBank: many estimator variants stepped together over one fleet axis.

A variant is a :class:`VariantSpec` (name, kind, preset, hyperparameter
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

Honest outputs: given the signals the fleet's sensors measure (``signals``),
a variant whose quantity lacks a signal its kind ``requires`` reports that
quantity's outputs (:data:`~estimators.base.QUANTITY_OUTPUTS`) as NaN, a
number no information supports being worse than none.

On the compiled path (:mod:`estimators.kernels`) the variants of one kernel
family are stepped in one call (:mod:`estimators.kernels.plan`); variants
without a kernel (plugins) run their own ``step`` as above.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from collections.abc import Mapping, Sequence, Set

import numpy as np

from estimators.base import QUANTITY_OUTPUTS, Estimator, supported_quantities
from estimators.features import FrameFeatures, remember_wheel_speed
from estimators.frame import SIGNALS, Frame, VehicleParams
from estimators.kernels import step_bank
from estimators.presets import PRESETS, preset_params
from estimators.registry import REGISTRY, check_params, create

TRUE_MASS = "true"
DEFAULT_MASS_SOURCE = "mffrls"
_MASS_KINDS = {"mass", "mass+slope"}
#: Keys of an ``[[estimators]]`` table.
VARIANT_KEYS = ("name", "kind", "preset", "params", "mass_source")


@dataclass(frozen=True)
class VariantSpec:
    """One estimator variant: a name, a kind, a preset, overrides and its mass source.

    Attributes
    ----------
    name : str
        Unique name; the prefix of its recorded columns ``<name>.<output>``.
    kind : str
        A built-in kind, an installed entry point or an import path
        ``"module:Class"`` (:func:`estimators.registry.resolve`).
    params : mapping
        Hyperparameters given explicitly; they override the preset's.
    mass_source : str
        Mass variant the estimator reads if it needs a mass, or ``"true"``.
    preset : str or None
        Named hyperparameter set of the kind (:mod:`estimators.presets`).
    """

    name: str
    kind: str
    params: Mapping[str, object] = field(default_factory=dict)
    mass_source: str = DEFAULT_MASS_SOURCE
    preset: str | None = None

    @classmethod
    def from_dict(cls, table: Mapping[str, object], where: str = "[[estimators]]") -> VariantSpec:
        """From an experiment table {name, kind, preset?, params?, mass_source?}; ValueError names bad keys."""
        if not isinstance(table, Mapping):
            raise ValueError(f"{where} = {table!r} must be a table {{name = ..., kind = ...}}")
        unknown = sorted(set(table) - set(VARIANT_KEYS))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {({k: table[k] for k in unknown})}; "
                             f"allowed: {sorted(VARIANT_KEYS)}")
        for key in ("name", "kind"):
            if key not in table:
                raise ValueError(f"{where}: missing field {key!r} (a non-empty string)")
            if not isinstance(table[key], str) or not table[key]:
                raise ValueError(f"{where}: field {key!r} must be a non-empty string, got {table.get(key)!r}")
        params = table.get("params", {})
        if not isinstance(params, Mapping):
            raise ValueError(f"{where}: field 'params' must be a table, got {params!r}")
        preset = table.get("preset")
        if preset is not None and (not isinstance(preset, str) or not preset):
            raise ValueError(f"{where}: field 'preset' must be a non-empty string, got {preset!r}")
        mass_source = table.get("mass_source", DEFAULT_MASS_SOURCE)
        if not isinstance(mass_source, str) or not mass_source:
            raise ValueError(f"{where}: field 'mass_source' must be a variant name or \"true\", got {mass_source!r}")
        return cls(table["name"], table["kind"], dict(params), mass_source, preset)

    def resolved_params(self) -> dict[str, object]:
        """The preset's hyperparameters updated by the explicit ``params``; ValueError for an unknown preset."""
        base = preset_params(self.kind, self.preset) if self.preset is not None else {}
        return {**base, **self.params}

    def resolved(self) -> VariantSpec:
        """This variant with :meth:`resolved_params` as its ``params``.

        That is what it runs, whatever the preset holds later.
        """
        return replace(self, params=self.resolved_params())

    def settings(self) -> dict[str, object]:
        """What the variant runs: name, kind, resolved params and mass source (the same however it is spelled)."""
        return {"name": self.name, "kind": self.kind, "params": self.resolved_params(),
                "mass_source": self.mass_source}


def default_variants() -> list[VariantSpec]:
    """Every registered estimator with paper defaults, named after its kind."""
    return [VariantSpec(kind, kind) for kind in REGISTRY]


def preset_variants(preset: str, mass_source: str = DEFAULT_MASS_SOURCE) -> list[VariantSpec]:
    """One variant ``<kind>_<preset>`` of each built-in kind that has ``preset`` (ValueError: no such preset)."""
    if preset not in PRESETS:
        raise ValueError(f"no built-in preset {preset!r}; presets: {', '.join(PRESETS)}")
    return [VariantSpec(f"{kind}_{preset}", kind, mass_source=mass_source, preset=preset)
            for kind in PRESETS[preset]]


def validate_variants(specs: Sequence[VariantSpec], where: str = "[[estimators]]") -> None:
    """ValueError for duplicate names, unknown kinds, presets or parameters, or a bad mass source."""
    names = [s.name for s in specs]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"{where}: duplicate variant name(s) {duplicates}")
    classes = {}
    for s in specs:
        try:
            classes[s.name] = check_params(s.kind, s.resolved_params())
        except ValueError as err:
            raise ValueError(f"{where}: variant {s.name!r}: {err}") from None
    quantities = {name: cls.quantity for name, cls in classes.items()}
    for s in specs:
        if not classes[s.name].needs_mass or s.mass_source == TRUE_MASS:
            continue
        if s.mass_source not in quantities or quantities[s.mass_source] not in _MASS_KINDS:
            raise ValueError(f"{where}: variant {s.name!r} has mass_source={s.mass_source!r}, which is neither "
                             f"{TRUE_MASS!r} nor a mass variant among "
                             f"{sorted(n for n, q in quantities.items() if q in _MASS_KINDS)}")


class EstimatorBank:
    """Steps a list of variants over one fleet axis.

    Parameters
    ----------
    variants : sequence of VariantSpec or of dicts
        The variants (validated, see :func:`validate_variants`).
    signals : set of str, optional
        The frame signals (:data:`~estimators.frame.SIGNALS`) the sensors measure; default all.

    Attributes
    ----------
    estimators_ : dict[str, Estimator]
        One estimator per variant name, in stepping order (mass variants first).
    unsupported_ : dict[str, tuple[str, ...]]
        Variant -> the outputs ``signals`` do not support (NaN in every step), for the variants that have any.
    previous_speed_ : ndarray (N,)
        Wheel speed of the previous step per slot (NaN after a reset), for the shared
        differentiated wheel speed.
    """

    def __init__(self, variants: Sequence[VariantSpec | Mapping[str, object]], signals: Set[str] | None = None):
        specs = [v if isinstance(v, VariantSpec) else VariantSpec.from_dict(v, f"[[estimators]] #{i + 1}")
                 for i, v in enumerate(variants)]
        validate_variants(specs)
        self.variants = tuple(specs)
        self.signals = frozenset(SIGNALS if signals is None else signals)

    @classmethod
    def default(cls) -> EstimatorBank:
        """A bank of :func:`default_variants`."""
        return cls(default_variants())

    def bind(self, vehicle: VehicleParams) -> EstimatorBank:
        """Create and bind every estimator for the vehicle's N slots."""
        built = {s.name: create(s.kind, **s.resolved_params()) for s in self.variants}
        order = sorted(self.variants, key=lambda s: built[s.name].quantity not in _MASS_KINDS)
        self.estimators_: dict[str, Estimator] = {s.name: built[s.name].bind(vehicle) for s in order}
        self._mass_source = {s.name: s.mass_source for s in self.variants}
        self.unsupported_ = {}
        for name, est in self.estimators_.items():
            lacking = [q for q, missing in supported_quantities(type(est), self.signals).items() if missing]
            outputs = tuple(o for q in lacking for o in QUANTITY_OUTPUTS[q] if o in est.outputs)
            if outputs:
                self.unsupported_[name] = outputs
        self.vehicle_ = vehicle
        self.previous_speed_ = np.full(vehicle.n_slots, np.nan)
        return self

    def reset(self, slots: np.ndarray) -> None:
        """Fresh state in ``slots`` for every estimator."""
        for est in self.estimators_.values():
            est.reset(slots)
        self.previous_speed_[slots] = np.nan

    def start_trip(self, slots: np.ndarray) -> None:
        """The trucks in ``slots`` start another trip: :meth:`Estimator.start_trip` of every estimator."""
        for est in self.estimators_.values():
            est.start_trip(slots)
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
        return self.without_unsupported(results) if self.unsupported_ else results

    def without_unsupported(self, results: Mapping[str, Mapping[str, np.ndarray]]) -> dict[str, dict]:
        """``results`` ({variant: {output: array}}) with the :attr:`unsupported_` outputs as new NaN arrays.

        A new outer dict; only the variants with unsupported outputs get new output dicts, the others' are
        ``results``' own.
        """
        out = dict(results)
        for name, unsupported in self.unsupported_.items():
            out[name] = {**results[name], **{output: np.full(np.shape(results[name][output]), np.nan)
                                             for output in unsupported}}
        return out
