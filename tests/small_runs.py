"""Builders of the small experiments the process-level tests run, and helpers to run and watch them.

The tests of runs in processes (resume, batch, replay, machine faults, worker loss) each run a small
experiment of a few trucks for a minute or so: :func:`experiment_toml` writes its file from keyword
settings, :func:`start_massgrade` starts ``massgrade`` in a process and :func:`wait_for_chunks`
waits until a run has written some chunks.  The fixtures ``experiment_file`` and ``uninterrupted_run``
(tests/conftest.py) write a test module's ``EXPERIMENT`` and run it once.  Importable from every test
directory (``from small_runs import ...``): pytest's default import mode (``prepend``) puts tests/,
the root conftest's directory, on ``sys.path``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from analysis.rundir import MANIFEST_FILE, read_manifest


def toml_value(value) -> str:
    """``value`` as a TOML value: a dict as an inline table, a list as an array, a number, string or bool as JSON
    spells it (the same in TOML)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return json.dumps(value)


def _toml_key(key: str) -> str:
    return key if key.replace("_", "a").isalnum() else json.dumps(key)


def estimator_tables(*kinds: str) -> str:
    """One ``[[estimators]]`` table per kind, the variant named after its kind."""
    return "".join(f'\n[[estimators]]\nname = "{kind}"\nkind = "{kind}"\n' for kind in kinds)


def experiment_toml(name: str, seed: int, estimators: Sequence[str] = ("mffrls",), **keys) -> str:
    """The text of an experiment file.

    Parameters
    ----------
    name, seed
        The experiment's name and seed.
    estimators : sequence of str
        Kinds of the ``[[estimators]]`` tables (:func:`estimator_tables`), written last.
    **keys
        Further top-level keys: a dict is a ``[table]`` of its keys (``run = {"duration_s": 60.0}``), any
        other value a key of its own (``faults = "paper"``).
    """
    top = {"name": name, "seed": seed, **{key: value for key, value in keys.items() if not isinstance(value, dict)}}
    lines = [f"{_toml_key(key)} = {toml_value(value)}" for key, value in top.items()]
    for table, entries in keys.items():
        if isinstance(entries, dict):
            lines += [f"[{table}]", *(f"{_toml_key(key)} = {toml_value(value)}" for key, value in entries.items())]
    return "\n".join(lines) + "\n" + estimator_tables(*estimators)


def massgrade_command(*args: str) -> list[str]:
    """The command line of ``massgrade args`` run by this interpreter."""
    return [sys.executable, "-m", "runner.cli.main", *args]


def start_massgrade(*args: str) -> subprocess.Popen:
    """``massgrade args`` started in a process, its stdout and stderr piped as text."""
    return subprocess.Popen(massgrade_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_chunks(directory: Path, chunks: int, manifests: str = MANIFEST_FILE, timeout_s: float = 240) -> Path:
    """The first run directory among ``directory.glob(manifests)``'s parents whose manifest lists ``chunks``
    chunks or more, polled every 50 ms; AssertionError after ``timeout_s`` seconds."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for manifest in directory.glob(manifests):
            try:
                if len(read_manifest(manifest.parent)["chunks"]) >= chunks:
                    return manifest.parent
            except ValueError:  # being replaced right now
                pass
        time.sleep(0.05)
    raise AssertionError(f"no run of {directory} wrote {chunks} chunks in {timeout_s} s")
