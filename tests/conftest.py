"""Fixtures for every test directory: users' estimator packages, written as a user would write them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs" / "estimators.md"


def worked_example_code() -> str:
    """The complete estimator of docs/estimators.md ("A worked example"), as printed there."""
    section = DOCS.read_text()[DOCS.read_text().index("## A worked example"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.fixture(scope="session")
def plugin_package():
    """Factory ``plugin_package(directory, package, modules={}) -> Path``: a package of the user's modules.

    The package holds ``smoothed.py`` (the docs' worked example, class ``SmoothedSlope``) and
    ``modules`` (file stem -> source).  Names must be unique per test: Python caches imported modules.
    """

    def make(directory: Path, package: str, modules: dict[str, str] | None = None) -> Path:
        root = Path(directory) / package
        root.mkdir(parents=True)
        (root / "__init__.py").write_text("")
        (root / "smoothed.py").write_text(worked_example_code())
        for stem, source in (modules or {}).items():
            (root / f"{stem}.py").write_text(source)
        return root

    return make


@pytest.fixture
def installed_distribution(monkeypatch):
    """Factory ``installed_distribution(directory, name, entry_points)``: a distribution on ``sys.path``.

    Writes ``<name>-0.1.dist-info`` (METADATA and ``entry_points.txt`` with ``entry_points``,
    name -> "module:Class", in the ``massgrade.estimators`` group) into ``directory`` and puts
    ``directory`` first on ``sys.path``, which is where :mod:`importlib.metadata` finds installed
    distributions.
    """

    def make(directory: Path, name: str, entry_points: dict[str, str]) -> None:
        info = Path(directory) / f"{name}-0.1.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
        lines = "".join(f"{key} = {value}\n" for key, value in entry_points.items())
        (info / "entry_points.txt").write_text(f"[massgrade.estimators]\n{lines}")
        monkeypatch.syspath_prepend(str(directory))

    return make
