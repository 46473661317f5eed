"""Fixtures for every test directory, and the check that keeps the ``sumo`` marker honest.

Fixtures: users' estimator packages, written as a user would write them; a test module's small
experiment (its ``EXPERIMENT`` text, built with :mod:`small_runs`) and its uninterrupted run.

Marker check: a test that starts SUMO (``libsumo.start``), netconvert or any other process
(``subprocess.Popen``, ``multiprocessing``: batch workers, the CLI in a subprocess, Dask) while it
is not marked ``@pytest.mark.sumo`` fails at that call, in its set-up or its body, so that
``make test-fast`` (``-m "not sumo and not slow"``) never starts one.
"""

from __future__ import annotations

import functools
import multiprocessing.process
import re
import subprocess
from pathlib import Path

import libsumo
import pytest
from small_runs import start_massgrade

DOCS = Path(__file__).resolve().parents[1] / "docs" / "estimators.md"

#: The marker a test needs to start SUMO, netconvert or another process.
SUMO_MARKER = "sumo"
#: The test being set up, run or torn down (None between tests).
_RUNNING: dict[str, pytest.Item | None] = {"item": None}


def _only_in_marked_tests(start):
    """``start`` wrapped so that it raises inside a running test that lacks :data:`SUMO_MARKER`."""

    @functools.wraps(start)
    def guarded(*args, **kwargs):
        item = _RUNNING["item"]
        if item is not None and item.get_closest_marker(SUMO_MARKER) is None:
            raise RuntimeError(f"{item.nodeid} starts SUMO, netconvert or a process: "
                               f"mark it @pytest.mark.{SUMO_MARKER}")
        return start(*args, **kwargs)

    return guarded


libsumo.start = _only_in_marked_tests(libsumo.start)
subprocess.Popen.__init__ = _only_in_marked_tests(subprocess.Popen.__init__)
multiprocessing.process.BaseProcess.start = _only_in_marked_tests(multiprocessing.process.BaseProcess.start)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item):
    """Track the running test for :func:`_only_in_marked_tests`."""
    _RUNNING["item"] = item
    try:
        yield
    finally:
        _RUNNING["item"] = None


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


@pytest.fixture(scope="module")
def experiment_file(request, tmp_path_factory) -> Path:
    """The test module's ``EXPERIMENT`` (the text of an experiment file) written to a file of its own."""
    path = tmp_path_factory.mktemp(request.module.__name__.rpartition(".")[2]) / "experiment.toml"
    path.write_text(request.module.EXPERIMENT)
    return path


@pytest.fixture(scope="module")
def uninterrupted_run(experiment_file) -> Path:
    """The run directory of ``massgrade run experiment_file --quiet`` in a process, run once per module to its end."""
    out = experiment_file.parent / "whole"
    run = start_massgrade("run", str(experiment_file), "--out", str(out), "--quiet")
    _stdout, stderr = run.communicate(timeout=600)
    assert run.returncode == 0, stderr
    return out
