"""The layout rules, by an AST scan of the source (nothing is imported for rules 1-4).

1. Import direction: ``sumo_net`` and ``estimators`` import nothing of the other three
   packages; ``analysis`` never imports ``runner``.
2. No module imports a name starting with ``_`` from another top-level package or
   another subpackage.
3. Every name that code outside a subpackage (other subpackages, other packages, the
   tests) imports from that subpackage's modules is in the subpackage's ``__all__``.
   A subpackage is ``<package>.<sub>`` when ``<sub>`` is a directory with an
   ``__init__.py``; the top-level modules of a package (``sumo_net.fleet``,
   ``estimators.frame``) belong to the package itself.
4. No module has more than 400 lines, no function more than 80.

Each failure names the module, the import or function, and the rule.
"""

from __future__ import annotations

import ast
import importlib
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sumo_net", "estimators", "runner", "analysis")
#: The packages of ours each package may import, besides itself.
MAY_IMPORT = {"sumo_net": set(), "estimators": set(), "analysis": {"sumo_net", "estimators"},
              "runner": {"sumo_net", "estimators", "analysis"}}
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80


@dataclass(frozen=True)
class Import:
    """One imported name (``name`` None for ``import module``) of one of our packages."""

    importer: str
    line: int
    module: str
    name: str | None

    def where(self) -> str:
        what = f"import {self.module}" if self.name is None else f"from {self.module} import {self.name}"
        return f"{self.importer}:{self.line} `{what}`"


def module_name(root: Path, path: Path) -> str:
    """Dotted name of the module at ``path`` (a package is named by its directory)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def unit_of(root: Path, module: str) -> str:
    """The subpackage that owns ``module``: ``pkg.sub`` when ``pkg/sub`` is a package, else ``pkg``."""
    parts = module.split(".")
    if len(parts) >= 2 and (root / parts[0] / parts[1] / "__init__.py").is_file():
        return ".".join(parts[:2])
    return parts[0]


def is_module(root: Path, module: str) -> bool:
    """Whether ``module`` is a module or package of the source tree under ``root``."""
    path = root.joinpath(*module.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


@cache
def parsed(root: Path, directories: tuple[str, ...]) -> tuple[tuple[str, Path, str, ast.Module], ...]:
    """(module name, path, text, tree) of every Python file under ``root/<directory>``."""
    files = sorted(p for d in directories for p in (root / d).rglob("*.py") if "__pycache__" not in p.parts)
    return tuple((module_name(root, p), p, p.read_text(), ast.parse(p.read_text(), str(p))) for p in files)


def imports(tree: ast.Module, importer: str, packages: tuple[str, ...] = PACKAGES) -> Iterator[Import]:
    """The absolute imports of ``packages`` anywhere in ``tree`` (also inside functions)."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module.split(".")[0] in packages:
            yield from (Import(importer, node.lineno, node.module, alias.name) for alias in node.names)
        elif isinstance(node, ast.Import):
            yield from (Import(importer, node.lineno, alias.name, None) for alias in node.names
                        if alias.name.split(".")[0] in packages)


def declared_exports(root: Path, unit: str) -> set[str] | None:
    """The literal ``__all__`` of ``unit``'s ``__init__.py`` (None where it has none)."""
    tree = ast.parse(root.joinpath(*unit.split("."), "__init__.py").read_text())
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return set(ast.literal_eval(node.value))
    return None


def direction_failures(root: Path) -> list[str]:
    """Rule 1 over the four packages."""
    failures = []
    for name, _path, _text, tree in parsed(root, PACKAGES):
        package = name.split(".")[0]
        for imp in imports(tree, name):
            target = imp.module.split(".")[0]
            if target != package and target not in MAY_IMPORT[package]:
                failures.append(f"{imp.where()}: rule 1, {package} may not import {target} "
                                f"(it may import: {', '.join(sorted(MAY_IMPORT[package])) or 'nothing of ours'})")
    return failures


def private_failures(root: Path) -> list[str]:
    """Rule 2 over the four packages."""
    failures = []
    for name, _path, _text, tree in parsed(root, PACKAGES):
        for imp in imports(tree, name):
            if imp.name and imp.name.startswith("_") and unit_of(root, imp.module) != unit_of(root, name):
                failures.append(f"{imp.where()}: rule 2, private name {imp.name!r} of another subpackage "
                                f"({unit_of(root, imp.module)})")
    return failures


def cross_unit_names(root: Path, directories: tuple[str, ...] = (*PACKAGES, "tests")) -> Iterator[tuple[str, Import]]:
    """(owning subpackage, import) of every public name imported from outside the subpackage that owns it.

    The tests are outside every subpackage.  Submodules imported by name
    (``from runner.sim import loop``) are modules, not names, and are left out.
    """
    for name, _path, _text, tree in parsed(root, directories):
        home = "tests" if name.split(".")[0] == "tests" else unit_of(root, name)
        for imp in imports(tree, name):
            unit = unit_of(root, imp.module)
            if (imp.name is None or unit == home or imp.name.startswith("_")
                    or is_module(root, f"{imp.module}.{imp.name}")):
                continue
            yield unit, imp


def export_failures(root: Path) -> list[str]:
    """Rule 3 over the four packages and the tests."""
    failures = []
    for unit, imp in cross_unit_names(root):
        exports = declared_exports(root, unit)
        if exports is None or imp.name not in exports:
            failures.append(f"{imp.where()}: rule 3, {imp.name!r} is not in {unit}.__all__"
                            + (" (it has no __all__)" if exports is None else ""))
    return failures


def size_failures(root: Path) -> list[str]:
    """Rule 4 over the four packages."""
    failures = []
    for name, _path, text, tree in parsed(root, PACKAGES):
        if (n := len(text.splitlines())) > MAX_MODULE_LINES:
            failures.append(f"{name}: rule 4, {n} lines (at most {MAX_MODULE_LINES})")
        for node in ast.walk(tree):
            if (isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
                    and (n := node.end_lineno - node.lineno + 1) > MAX_FUNCTION_LINES):
                failures.append(f"{name}:{node.lineno} function {node.name}: rule 4, {n} lines "
                                f"(at most {MAX_FUNCTION_LINES})")
    return failures


RULES = {"direction": direction_failures, "private": private_failures, "exports": export_failures,
         "size": size_failures}


def test_the_scan_sees_every_package_and_the_tests():
    modules = {name.split(".")[0] for name, *_ in parsed(ROOT, (*PACKAGES, "tests"))}
    assert modules == {*PACKAGES, "tests"}
    assert len(parsed(ROOT, PACKAGES)) > 100
    assert sum(1 for _ in cross_unit_names(ROOT)) > 500  # the exports rule has imports to check


@pytest.mark.parametrize("rule", RULES)
def test_the_source_keeps_the_layout_rule(rule):
    failures = RULES[rule](ROOT)
    assert not failures, f"{len(failures)} layout failure(s):\n" + "\n".join(failures)


def _units_with_exports() -> list[str]:
    return sorted({unit for unit, _ in cross_unit_names(ROOT)})


@pytest.mark.parametrize("unit", _units_with_exports())
def test_each_declared_export_is_the_object_of_its_module_and_in_dir(unit):
    package = importlib.import_module(unit)
    names = {}
    for owner, imp in cross_unit_names(ROOT):
        if owner == unit:
            names.setdefault(imp.name, imp.module)
    assert names and set(names) <= set(package.__all__) <= set(dir(package))
    for name, module in names.items():
        assert getattr(package, name) is getattr(importlib.import_module(module), name), f"{unit}.{name}"


VIOLATIONS = {
    "sumo_net/net.py": "from runner.sim.loop import run_loop\n",
    "analysis/report/page.py": "from runner.cli import main\nfrom analysis.metrics.summary import _hidden, shown\n",
    "analysis/metrics/__init__.py": '__all__ = ["other"]\n',
    "analysis/metrics/summary.py": "def shown():\n" + "    x = 1\n" * 80 + "def _hidden():\n    pass\n",
    "runner/sim/loop.py": "x = 1\n" * 401,
    "runner/__init__.py": "", "runner/cli/__init__.py": "", "runner/sim/__init__.py": "",
    "sumo_net/__init__.py": "", "analysis/__init__.py": "", "analysis/report/__init__.py": "",
    "estimators/__init__.py": "", "tests/test_x.py": "from runner.sim.loop import run_loop\n",
}


def test_each_rule_names_the_module_the_import_and_the_rule_of_a_violation(tmp_path):
    for relative, text in VIOLATIONS.items():
        (tmp_path / relative).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / relative).write_text(text)
    found = {rule: check(tmp_path) for rule, check in RULES.items()}
    assert found["direction"] == [
        "analysis.report.page:1 `from runner.cli import main`: rule 1, analysis may not import runner "
        "(it may import: estimators, sumo_net)",
        "sumo_net.net:1 `from runner.sim.loop import run_loop`: rule 1, sumo_net may not import runner "
        "(it may import: nothing of ours)"]
    assert found["private"] == ["analysis.report.page:2 `from analysis.metrics.summary import _hidden`: "
                                "rule 2, private name '_hidden' of another subpackage (analysis.metrics)"]
    assert found["exports"] == [
        "analysis.report.page:1 `from runner.cli import main`: rule 3, 'main' is not in runner.cli.__all__ "
        "(it has no __all__)",
        "analysis.report.page:2 `from analysis.metrics.summary import shown`: rule 3, 'shown' is not in "
        "analysis.metrics.__all__",
        "sumo_net.net:1 `from runner.sim.loop import run_loop`: rule 3, 'run_loop' is not in runner.sim.__all__ "
        "(it has no __all__)",
        "tests.test_x:1 `from runner.sim.loop import run_loop`: rule 3, 'run_loop' is not in runner.sim.__all__ "
        "(it has no __all__)"]
    assert found["size"] == ["analysis.metrics.summary:1 function shown: rule 4, 81 lines (at most 80)",
                             "runner.sim.loop: rule 4, 401 lines (at most 400)"]
