"""Registry: estimator names -> (class, paper-default hyperparameters).

Paper defaults (Liu 2025, World Electric Vehicle Journal 16(3):172, §5.1):
MFFRLS λ = 0.9995, c = 200 (N, the units of y); slope filters
Q = diag(0.95, 1e-4), R = diag(1e-3, 1e-3), χ² quantiles M1 = 0.02,
M2 = 4.605, compensator γ = diag(0.5e-2 × 6), IMM transition
[[0.98, 0.02], [0.01, 0.99]].  ``rls_mf`` follows Vahidi, Stefanopoulou &
Peng (2005, Vehicle System Dynamics 43(1):31-55); its forgetting factors
(mass 0.9995, grade 0.95 at 10 Hz) are chosen here, not taken from that paper.
The defaults below are the classes' own ``__init__`` defaults made explicit,
so one table states what "paper defaults" means.

The map-aided kinds (:data:`MAP_AIDED`) read the frame's grade map
(``map_grade_rad``, ``map_grade_std_rad``; ``[estimation] grade_map`` of an
experiment); without a map they are their plain twins (the CAN-only
``mffrls_map_grade`` then assumes a flat road).  They are built in but not
part of "every kind" (:data:`REGISTRY`, what an experiment without
``[[estimators]]`` runs).

A kind that is not in either table is resolved as a plugin, an import path
``"module:Class"`` or an installed entry point (:mod:`estimators.plugins`).
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from collections.abc import Mapping

from estimators import plugins
from estimators.base import Estimator
from estimators.joint import CalibratedJointEKF, JointEKF
from estimators.mass import (FFRLS, MFFRLS, ExcitedMFFRLS, MapGradeMFFRLS, MapOffsetMFFRLS, MFFRLSOffset,
                             RLSMultipleForgetting, ScaledMFFRLS, ScaledMFFRLSOffset, ShiftMass)
from estimators.slope import (PAPER_COMPENSATOR_WEIGHT, PAPER_GATE, PAPER_MEASUREMENT_NOISE, PAPER_PROCESS_NOISE,
                              PAPER_TRANSITION, CKFDynamic, CKFKinematic, EKFDynamic, EKFKinematic, IMMCKF,
                              MapCKFDynamic, MapCKFKinematic, MapIMMCKF)

_SLOPE = {"process_noise": PAPER_PROCESS_NOISE, "measurement_noise": PAPER_MEASUREMENT_NOISE, "gate": PAPER_GATE}
_DYNAMIC = {**_SLOPE, "compensator_weight": PAPER_COMPENSATOR_WEIGHT}

#: name -> (class, paper-default hyperparameters)
REGISTRY: dict[str, tuple[type[Estimator], dict[str, object]]] = {
    "ffrls": (FFRLS, {"forgetting": 0.9995}),
    "mffrls": (MFFRLS, {"forgetting": 0.9995, "huber_c": 200.0}),
    "mffrls_offset": (MFFRLSOffset, {"forgetting": 0.9995, "huber_c": 200.0}),
    "mffrls_scaled": (ScaledMFFRLS, {"forgetting": 0.9995, "huber_k": 1.345}),
    "mffrls_offset_scaled": (ScaledMFFRLSOffset, {"forgetting": 0.9995, "huber_k": 1.345}),
    "mffrls_excited": (ExcitedMFFRLS, {"forgetting": 0.9995, "huber_c": 200.0}),
    "rls_mf": (RLSMultipleForgetting, {"forgetting_mass": 0.9995, "forgetting_grade": 0.95}),
    "shift_mass": (ShiftMass, {}),
    "ckf_kinematic": (CKFKinematic, dict(_SLOPE)),
    "ckf_dynamic": (CKFDynamic, dict(_DYNAMIC)),
    "ekf_kinematic": (EKFKinematic, dict(_SLOPE)),
    "ekf_dynamic": (EKFDynamic, dict(_DYNAMIC)),
    "imm_ckf": (IMMCKF, {**_DYNAMIC, "transition": PAPER_TRANSITION}),
    "joint_ekf": (JointEKF, {}),
    "joint_ekf_calibrated": (CalibratedJointEKF, {}),
}
#: Map-aided kinds: name -> (class, defaults), those of the kind each adds the map to.
MAP_AIDED: dict[str, tuple[type[Estimator], dict[str, object]]] = {
    "mffrls_map_grade": (MapGradeMFFRLS, dict(REGISTRY["mffrls"][1])),
    "mffrls_map_offset": (MapOffsetMFFRLS, dict(REGISTRY["mffrls"][1])),
    "ckf_kinematic_map": (MapCKFKinematic, dict(_SLOPE)),
    "ckf_dynamic_map": (MapCKFDynamic, dict(_DYNAMIC)),
    "imm_ckf_map": (MapIMMCKF, dict(REGISTRY["imm_ckf"][1])),
}


#: The default of a hyperparameter that has none (:meth:`Kind.hyperparameters`).
REQUIRED = inspect.Parameter.empty


@dataclass(frozen=True)
class Kind:
    """What an estimator kind resolves to.

    Attributes
    ----------
    name : str
        The kind as written in an experiment file.
    cls : type of Estimator
    defaults : dict
        Hyperparameters :func:`create` passes unless overridden: the paper
        defaults for a built-in kind, none for a plugin (its ``__init__``
        defaults apply).
    origin : str
        ``"built-in"``, ``"entry point <module:Class> (<distribution>)"`` or ``"import path"``.
    """

    name: str
    cls: type[Estimator]
    defaults: Mapping[str, object]
    origin: str

    def hyperparameters(self) -> dict[str, object]:
        """Every hyperparameter with the value :func:`create` gives it by default (:data:`REQUIRED`: none)."""
        signature = inspect.signature(self.cls.__init__).parameters
        return {name: self.defaults.get(name, signature[name].default) for name in self.cls.hyperparameter_names()}


def _built_in() -> dict[str, tuple[type[Estimator], dict[str, object]]]:
    """Every built-in kind: :data:`REGISTRY` (the default variants) and :data:`MAP_AIDED`, as they are now."""
    return {**REGISTRY, **MAP_AIDED}


def resolve(kind: str) -> Kind:
    """The built-in kind, the import path ``"module:Class"`` or the installed entry point named ``kind``.

    Raises
    ------
    ValueError
        Unknown kind (the message lists the known ones), or a plugin that does not
        load (:class:`estimators.plugins.PluginError`).
    """
    built_in = _built_in()
    if kind in built_in:
        cls, defaults = built_in[kind]
        return Kind(kind, cls, dict(defaults), "built-in")
    if plugins.is_import_path(kind):
        return Kind(kind, plugins.load_import_path(kind), {}, "import path")
    points = plugins.entry_points()
    if kind in points:
        return Kind(kind, plugins.load_entry_point(points[kind]), {}, plugins.entry_point_origin(points[kind]))
    raise ValueError(f"unknown estimator kind {kind!r}; known: {sorted(built_in) + sorted(points)}, or an import "
                     "path 'package.module:ClassName'")


def estimator_class(kind: str) -> type[Estimator]:
    """The class of ``kind`` (:func:`resolve`)."""
    return resolve(kind).cls


def installed_kind_names() -> list[str]:
    """The built-in kinds (map-aided ones last), then the installed entry points not shadowed by a built-in name."""
    built_in = _built_in()
    return list(built_in) + sorted(set(plugins.entry_points()) - set(built_in))


def check_params(kind: str, params: Mapping[str, object]) -> type[Estimator]:
    """The class of ``kind``; ValueError naming an unknown kind or hyperparameter."""
    cls = estimator_class(kind)
    _check_names(kind, cls, params)
    return cls


def _check_names(kind: str, cls: type[Estimator], params: Mapping[str, object]) -> None:
    unknown = sorted(set(params) - set(cls.hyperparameter_names()))
    if unknown:
        raise ValueError(f"estimator {kind!r}: unknown hyperparameter(s) {({k: params[k] for k in unknown})}; "
                         f"known: {list(cls.hyperparameter_names())}")


def _shape_of(default: object) -> object:
    """What a value must look like to stand where ``default`` does: bool, number, str, or a nested tuple of those."""
    if isinstance(default, bool):
        return bool
    if isinstance(default, (int, float)):
        return float
    if isinstance(default, str):
        return str
    if isinstance(default, (tuple, list)):
        return tuple(_shape_of(item) for item in default)
    return None  # None or a required argument: the class checks it alone


def _fits(value: object, shape: object) -> bool:
    if shape is bool:
        return isinstance(value, bool)
    if shape is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)
    if shape is str:
        return isinstance(value, str)
    if isinstance(shape, tuple):
        return isinstance(value, (tuple, list)) and len(value) == len(shape) and all(map(_fits, value, shape))
    return True


def _describe(shape: object) -> str:
    if isinstance(shape, tuple):
        return f"a list of {len(shape)}: [{', '.join(_describe(s) for s in shape)}]"
    return {bool: "true or false", float: "a number (not NaN)", str: "a string"}[shape]


def _optional(cls: type[Estimator], name: str) -> bool:
    """Whether ``cls.__init__`` annotates hyperparameter ``name`` as optional (``... | None``): None switches it off."""
    parameter = inspect.signature(cls.__init__).parameters.get(name)
    return parameter is not None and "None" in str(parameter.annotation)


def _check_values(kind: Kind, overrides: Mapping[str, object]) -> None:
    """ValueError naming the first override whose type or shape is not that of the hyperparameter's default
    (None passes where the class annotates the hyperparameter as optional)."""
    defaults = kind.hyperparameters()
    for name, value in overrides.items():
        if value is None and _optional(kind.cls, name):
            continue
        shape = _shape_of(defaults[name])
        if shape is not None and not _fits(value, shape):
            raise ValueError(f"estimator {kind.name!r}: hyperparameter {name} = {value!r} must be {_describe(shape)}")


def create(kind: str, /, **overrides: object) -> Estimator:
    """A new estimator of ``kind`` with its defaults (the paper's for a built-in), updated by ``overrides``.

    Each override must have the type of the hyperparameter's default (a bool, a
    number other than NaN, a string, or a list of the same length and types);
    the class then checks its range.

    Raises
    ------
    ValueError
        Unknown kind or hyperparameter, a value of the wrong type or shape, or
        one the class refuses; the message names the hyperparameter and the value.
    """
    resolved = resolve(kind)
    _check_names(kind, resolved.cls, overrides)
    _check_values(resolved, overrides)
    return resolved.cls(**{**resolved.defaults, **overrides})
