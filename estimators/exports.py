"""Lazy re-exports of a package's public names (PEP 562): each is imported from its module on first use.

A package whose modules sit in an import cycle with another package (``runner.truck``
imports ``runner.sim.slots`` while ``runner.sim.loop`` imports ``runner.truck``) cannot
import its exports eagerly in ``__init__``; it declares them in a table instead::

    __all__ = ["SlotTable", "simulate"]
    __getattr__, __dir__ = lazy_exports(__name__, __all__, {
        "runner.sim.loop": ("simulate",),
        "runner.sim.slots": ("SlotTable",),
    })

``from runner.sim import SlotTable`` then imports ``runner.sim.slots`` only then; the
package's ``__all__``, ``dir()`` and star-import list the names as if they were eager.
The helper lives here, in the one package of ours that imports no other, so that every
package may use it.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence


def lazy_exports(package: str, exports: Sequence[str], modules: Mapping[str, Sequence[str]],
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package`` for the names of ``modules``.

    Call it at the end of the package's ``__init__``: the names of ``exports`` that
    ``modules`` does not list must be defined there already.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : sequence of str
        The package's ``__all__``: the names of ``modules`` and those ``__init__`` defines itself.
    modules : mapping of str to sequence of str
        Module name -> the names the package re-exports from it.

    Raises
    ------
    ValueError
        A name of ``modules`` is not in ``exports`` or is given twice, or a name of
        ``exports`` is neither in ``modules`` nor defined in the package.
    """
    home = {name: module for module, names in modules.items() for name in names}
    defined = vars(sys.modules[package])
    undeclared = sorted(set(home) - set(exports))
    missing = sorted(name for name in exports if name not in home and name not in defined)
    if undeclared or missing or len(home) != sum(len(names) for names in modules.values()):
        raise ValueError(f"{package}: the lazy exports and __all__ disagree (not in __all__: {undeclared}; "
                         f"neither lazy nor defined: {missing}; or a name is given twice)")

    def __getattr__(name: str) -> object:
        if name not in home:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home[name]), name)
        setattr(sys.modules[package], name, value)  # later look-ups find a plain attribute
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(home))

    return __getattr__, __dir__
