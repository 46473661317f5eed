"""estimators.exports.lazy_exports: names import on first use, __all__ and dir() list them, a bad table is refused."""

from __future__ import annotations

import sys
import types

import pytest

from estimators.exports import lazy_exports


@pytest.fixture
def package():
    """A throwaway package ``lazy_pkg`` that defines ``own`` itself; lazy names are added by the tests."""
    module = types.ModuleType("lazy_pkg")
    module.own = "defined in __init__"
    sys.modules["lazy_pkg"] = module
    yield module
    del sys.modules["lazy_pkg"]


def _declare(module, exports, modules):
    module.__all__ = exports
    module.__getattr__, module.__dir__ = lazy_exports("lazy_pkg", exports, modules)
    return module


def test_a_lazy_name_is_its_modules_object_and_is_kept_after_the_first_use(package):
    import math

    _declare(package, ["dedent", "own", "sqrt"], {"math": ("sqrt",), "textwrap": ("dedent",)})
    assert "sqrt" not in vars(package)
    assert package.sqrt is math.sqrt
    assert vars(package)["sqrt"] is math.sqrt
    from lazy_pkg import dedent  # the import statement goes through the same __getattr__

    assert dedent("  a") == "a"


def test_dir_lists_the_lazy_names_and_an_unknown_name_is_an_attribute_error(package):
    _declare(package, ["own", "sqrt"], {"math": ("sqrt",)})
    assert {"own", "sqrt"} <= set(dir(package))
    with pytest.raises(AttributeError, match="module 'lazy_pkg' has no attribute 'cos'"):
        _ = package.cos


@pytest.mark.parametrize("exports, modules", [
    (["sqrt", "cos"], {"math": ("sqrt",)}),  # __all__ names one that is neither lazy nor defined
    (["own"], {"math": ("sqrt",)}),  # a lazy name missing from __all__
    (["sqrt"], {"math": ("sqrt",), "cmath": ("sqrt",)}),  # a name from two modules
])
def test_a_table_that_disagrees_with_all_is_refused(package, exports, modules):
    with pytest.raises(ValueError, match="lazy_pkg: the lazy exports and __all__ disagree"):
        lazy_exports("lazy_pkg", exports, modules)
