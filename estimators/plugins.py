"""Estimator kinds from outside the package: import paths and entry points.

A kind that is not built in (:data:`estimators.registry.REGISTRY`) names
either

* an **import path** ``"package.module:ClassName"`` — the module is imported
  with :func:`importlib.import_module`, installed or found in the working
  directory (appended to ``sys.path``, so installed packages come first), or
* an **entry point** of the group :data:`ENTRY_POINT_GROUP`
  (``massgrade.estimators``) of an installed distribution, whose name is the
  kind and whose value is such an import path, e.g. in the plugin's
  ``pyproject.toml``::

      [project.entry-points."massgrade.estimators"]
      my_filter = "my_package.filters:MyFilter"

Either way the object must be a concrete subclass of
:class:`estimators.base.Estimator` whose ``quantity`` is ``"mass"``,
``"slope"`` or ``"mass+slope"`` and whose ``outputs`` are names of the output
vocabulary :data:`estimators.base.OUTPUT_KEYS`, including ``mass_kg`` for a
mass and ``slope_rad`` for a slope quantity (a plugin cannot declare new
outputs: the recorder, the analysis and the scores know the units of these
only).  Anything else raises :class:`PluginError`, one line saying which kind
and what went wrong.

Worker processes that must import the same plugins (a batch's spawned
workers, Dask workers) get the directories added here from
:func:`plugin_dirs` and pass them to :func:`use_plugin_dirs`.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from importlib import metadata
from collections.abc import Iterable

from estimators.base import OUTPUT_KEYS, Estimator

#: Entry-point group through which installed distributions add estimator kinds.
ENTRY_POINT_GROUP = "massgrade.estimators"
#: The quantities an estimator may declare.
QUANTITIES = ("mass", "slope", "mass+slope")

_added_dirs: list[str] = []


class PluginError(ValueError):
    """A kind does not resolve to an estimator class; the message names the kind and the cause."""


def is_import_path(kind: str) -> bool:
    """The kind is written ``"module:ClassName"``."""
    return ":" in kind


def use_plugin_dirs(directories: Iterable[str]) -> None:
    """Make ``directories`` importable (appended to ``sys.path`` if absent) and remember them."""
    for directory in directories:
        if directory not in sys.path:
            sys.path.append(directory)
        if directory not in _added_dirs:
            _added_dirs.append(directory)


def plugin_dirs() -> list[str]:
    """The directories this process made importable for plugins, for its worker processes."""
    return list(_added_dirs)


def load_import_path(kind: str) -> type[Estimator]:
    """The estimator class ``"module:ClassName"`` names (the working directory importable).

    Raises
    ------
    PluginError
        The module does not import, has no such attribute, or it is not an estimator class.
    """
    module_name, _, attribute = kind.partition(":")
    if not module_name or not attribute:
        raise PluginError(f"kind {kind!r}: an import path is 'package.module:ClassName'")
    use_plugin_dirs([os.getcwd()])
    try:
        module = importlib.import_module(module_name)
    except Exception as err:
        raise PluginError(f"kind {kind!r}: module {module_name!r} does not import "
                          f"({type(err).__name__}: {err})") from None
    obj: object = module
    for part in attribute.split("."):
        if not hasattr(obj, part):
            raise PluginError(f"kind {kind!r}: module {module_name!r} has no attribute {attribute!r}")
        obj = getattr(obj, part)
    return checked_class(kind, obj)


def entry_points() -> dict[str, metadata.EntryPoint]:
    """The installed entry points of :data:`ENTRY_POINT_GROUP` by name (the first of a repeated name)."""
    found: dict[str, metadata.EntryPoint] = {}
    for point in metadata.entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(point.name, point)
    return found


def entry_point_origin(point: metadata.EntryPoint) -> str:
    """``"entry point <value> (<distribution>)"``."""
    distribution = point.dist.name if point.dist is not None else "unknown distribution"
    return f"entry point {point.value} ({distribution})"


def load_entry_point(point: metadata.EntryPoint) -> type[Estimator]:
    """The estimator class of an entry point.

    Raises
    ------
    PluginError
        Loading the entry point raises, or it is not an estimator class.
    """
    try:
        obj = point.load()
    except Exception as err:
        raise PluginError(f"kind {point.name!r}: {entry_point_origin(point)} of group {ENTRY_POINT_GROUP!r} "
                          f"raised {type(err).__name__}: {err}") from None
    return checked_class(point.name, obj)


def checked_class(kind: str, obj: object) -> type[Estimator]:
    """``obj`` if it is a usable estimator class (module docstring), else :class:`PluginError`."""
    if not (inspect.isclass(obj) and issubclass(obj, Estimator)):
        raise PluginError(f"kind {kind!r}: {obj!r} is not an estimator class "
                          "(a subclass of estimators.base.Estimator)")
    if inspect.isabstract(obj):
        missing = sorted(getattr(obj, "__abstractmethods__", ()))
        raise PluginError(f"kind {kind!r}: {obj.__name__} does not implement {', '.join(missing)}")
    quantity = getattr(obj, "quantity", None)
    if quantity not in QUANTITIES:
        raise PluginError(f"kind {kind!r}: {obj.__name__}.quantity = {quantity!r}; expected one of {QUANTITIES}")
    outputs = getattr(obj, "outputs", None)
    if not isinstance(outputs, tuple) or not outputs or any(name not in OUTPUT_KEYS for name in outputs):
        raise PluginError(f"kind {kind!r}: {obj.__name__}.outputs = {outputs!r} must be a non-empty tuple of "
                          f"names from estimators.base.OUTPUT_KEYS ({', '.join(OUTPUT_KEYS)})")
    needed = [name for part, name in (("mass", "mass_kg"), ("slope", "slope_rad"))
              if part in quantity.split("+") and name not in outputs]
    if needed:
        raise PluginError(f"kind {kind!r}: {obj.__name__}.quantity = {quantity!r} needs the output(s) "
                          f"{', '.join(needed)} in outputs = {outputs!r}")
    return obj
