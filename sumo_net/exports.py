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
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence


def lazy_exports(package: str, exports: Sequence[str], modules: Mapping[str, Sequence[str]],
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of ``package`` for the names of ``modules``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : sequence of str
        The package's ``__all__``; it must hold exactly the names of ``modules``.
    modules : mapping of str to sequence of str
        Module name -> the names the package re-exports from it.

    Raises
    ------
    ValueError
        When ``exports`` and the names of ``modules`` differ, or a name is given twice.
    """
    home = {name: module for module, names in modules.items() for name in names}
    if sorted(home) != sorted(exports) or len(home) != sum(len(names) for names in modules.values()):
        raise ValueError(f"{package}: the lazy exports {sorted(home)} differ from __all__ {sorted(exports)}")

    def __getattr__(name: str) -> object:
        if name not in home:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home[name]), name)
        setattr(sys.modules[package], name, value)  # later look-ups find a plain attribute
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(home))

    return __getattr__, __dir__
