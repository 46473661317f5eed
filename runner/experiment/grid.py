"""Grid axes of an experiment file: one document, the Cartesian product of its axes, many experiments.

An experiment file may end with a ``[grid]`` table.  Each key is a dotted
path into the document, each value the list of values that key takes::

    [grid]
    seed = [1, 2, 3]
    "fleet.load" = ["uniform", { kg = [0, 3000, 5000] }]
    "sensors.wheel_speed_noise_mps" = [0.02, 0.05]
    "estimators.imm_fast.params.gate" = [[0.0, 13.82], [0.0, 9.21]]

A key may also be written unquoted (``fleet.n_trucks = [10, 20]``) or as a
sub-table (``[grid.fleet]``): TOML makes nested tables of those, which
:func:`grid_axes` reads back as the dotted key ``"fleet.n_trucks"``.

A path walks tables by key; in an array of tables (``[[estimators]]``,
``[[faults]]``) it picks the element by its ``name``.  The grid expands to
the product of the axes, ``seed`` first and then in the file's order
(3 × 2 × 2 × 2 = 24 experiments above).  Every point is validated with
:func:`runner.experiment.schema.parse_experiment` before anything runs: first each
axis value on its own (so an error names the grid key and the value), then
every combination.

A point is named ``<name>-seed<seed>`` followed by ``-<key>_<value>`` for
every other axis.  ``<key>`` is the last part of the dotted key, or the
whole key where two axes end alike; the value is written with letters,
digits, ``.``, ``+`` and ``-`` only (other runs of characters become ``_``,
an empty one ``empty``; a value longer than 32 characters is cut and
completed by 8 hex digits of its hash).  The point above with seed 2, fixed
loads, noise 0.05 and the second gate is
``study-seed2-load_kg_0_3000_5000-wheel_speed_noise_mps_0.05-gate_0.0_9.21``.
The name depends only on the point, not on its position in the grid, so a
point keeps its directory when values are added to an axis.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import re
from pathlib import Path
from typing import Any

from runner.experiment.schema import (
    TOP_KEYS,
    GRID_TABLE,
    Experiment,
    ExperimentError,
    parse_experiment,
    read_experiment_document,
)

#: Longest value slug in a run name before it is shortened with a hash.
MAX_SLUG_CHARS = 32
#: Arrays of tables whose elements a grid path picks by ``name``.
_NAMED_ARRAYS = ("estimators", "faults")


def grid_axes(doc: dict, source: str, seeds: list[int] | None = None) -> dict[str, list]:
    """The axes of the document's ``[grid]``, ``seed`` first; ``seeds`` replaces its seed axis.

    Raises
    ------
    ExperimentError
        ``[grid]`` is not a table, a key does not start with a top-level key
        of an experiment, a value is not a non-empty array or repeats a value,
        or ``seeds`` repeats a seed.
    """
    table = doc.get(GRID_TABLE, {})
    if not isinstance(table, dict):
        raise ExperimentError(f"{source}: [{GRID_TABLE}] must be a table of dotted key = [values], got {table!r}")
    axes = {}
    for key, values in _dotted(table).items():
        head = key.split(".")[0]
        if head not in TOP_KEYS:
            raise ExperimentError(
                f"{source}: [{GRID_TABLE}] unknown key {key!r} (= {values!r}); a key is a dotted path "
                f"starting with one of: {', '.join(sorted(TOP_KEYS))}"
            )
        if not isinstance(values, list) or not values:
            raise ExperimentError(f"{source}: [{GRID_TABLE}] {key!r} = {values!r} must be a non-empty array of values")
        blobs = [_canonical(v) for v in values]
        repeated = next((v for v, b in zip(values, blobs) if blobs.count(b) > 1), None)
        if repeated is not None:
            raise ExperimentError(f"{source}: [{GRID_TABLE}] {key!r} lists the value {repeated!r} twice")
        axes[key] = values
    if seeds is not None:
        repeated = next((seed for seed in seeds if list(seeds).count(seed) > 1), None)
        if repeated is not None:
            raise ExperimentError(f"--seeds {' '.join(map(str, seeds))}: lists the seed {repeated} twice")
        axes["seed"] = list(seeds)
    return {"seed": axes.pop("seed"), **axes} if "seed" in axes else axes


def _dotted(table: dict, prefix: str = "") -> dict:
    """``table`` with nested tables flattened into dotted keys (an axis value is an array, never a table)."""
    flat = {}
    for key, value in table.items():
        if isinstance(value, dict):
            flat.update(_dotted(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def with_value(doc: dict, key: str, value: Any, source: str) -> dict:
    """A deep copy of ``doc`` with ``value`` at the dotted path ``key`` (tables made as needed).

    Raises
    ------
    ExperimentError
        The path runs through something that is not a table, or names an
        element of ``[[estimators]]`` / ``[[faults]]`` that does not exist.
    """
    doc = copy.deepcopy(doc)
    parts = key.split(".")
    node = doc
    if parts[0] in _NAMED_ARRAYS and len(parts) > 1:
        if len(parts) < 3:
            raise ExperimentError(
                f"{source}: [{GRID_TABLE}] {key!r}: name a key inside the element, e.g. '{key}.params.<name>'"
            )
        node, parts = _named_element(doc, parts[0], parts[1], key, source), parts[2:]
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ExperimentError(f"{source}: [{GRID_TABLE}] {key!r}: {part!r} is {child!r}, not a table")
        node = child
    node[parts[-1]] = copy.deepcopy(value)
    return doc


def _named_element(doc: dict, array: str, name: str, key: str, source: str) -> dict:
    elements = doc.get(array)
    if not isinstance(elements, list):
        raise ExperimentError(f"{source}: [{GRID_TABLE}] {key!r}: "
                              f"the experiment has no [[{array}]] tables to pick from")
    for element in elements:
        if isinstance(element, dict) and element.get("name") == name:
            return element
    names = [e.get("name") for e in elements if isinstance(e, dict)]
    raise ExperimentError(f"{source}: [{GRID_TABLE}] {key!r}: no [[{array}]] named {name!r} "
                          f"(have: {', '.join(map(str, names))})")


def expand_grid(doc: dict, source: str, base: Path, seeds: list[int] | None = None) -> list[Experiment]:
    """Every point of the document's grid as a validated experiment, in product order.

    Parameters
    ----------
    doc : dict
        The parsed experiment file (with or without ``[grid]``).
    source : str
        Its file name, for messages.
    base : Path
        Folder that relative paths in the document are resolved against.
    seeds : list of int, optional
        Seed axis replacing the grid's (``massgrade batch --seeds``).

    Returns
    -------
    list of Experiment
        ``grid_point`` of each holds its axis values; without axes, the one
        experiment of the document.

    Raises
    ------
    ExperimentError
        A grid key or value is invalid (the message names the file, the grid
        key and the value), or two points would get the same name.
    """
    axes = grid_axes(doc, source, seeds)
    plain = {k: v for k, v in doc.items() if k != GRID_TABLE}
    for key, values in axes.items():
        for value in values:
            _parse_point(plain, {key: value}, source, base)
    experiments = [
        _parse_point(plain, dict(zip(axes, combination)), source, base)
        for combination in itertools.product(*axes.values())
    ]
    names = [run_name(e) for e in experiments]
    clash = next((n for n in names if names.count(n) > 1), None)
    if clash is not None:
        raise ExperimentError(f"{source}: [{GRID_TABLE}] two points would both be named {clash!r}; "
                              "make the values differ")
    return experiments


def _parse_point(doc: dict, point: dict, source: str, base: Path) -> Experiment:
    for key, value in point.items():
        doc = with_value(doc, key, value, source)
    try:
        experiment = parse_experiment(doc, source, base)
    except ExperimentError as err:
        if not point:  # no grid: the error is the document's own
            raise
        where = ", ".join(f"{k!r} = {v!r}" for k, v in point.items())
        reason = str(err).removeprefix(f"{source}: ")
        raise ExperimentError(f"{source}: [{GRID_TABLE}] {where}: {reason}") from None
    return dataclasses.replace(experiment, grid_point=dict(point))


def load_grid(path: str | Path | None = None, seeds: list[int] | None = None) -> list[Experiment]:
    """Read an experiment file and expand its grid (``None`` = the built-in default).

    Raises
    ------
    FileNotFoundError
        No such file.
    ExperimentError
        Invalid TOML, experiment or grid.
    """
    return expand_grid(*read_experiment_document(path), seeds=seeds)


def run_name(experiment: Experiment) -> str:
    """The directory name of a grid point (see the module docstring)."""
    leaves = [key.split(".")[-1] for key in experiment.grid_point]
    parts = [f"{experiment.name}-seed{experiment.seed}"]
    parts += [
        f"{leaf if leaves.count(leaf) == 1 else key}_{_slug(value)}"
        for key, leaf, value in zip(experiment.grid_point, leaves, experiment.grid_point.values())
        if key != "seed"
    ]
    return "-".join(parts)


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def _slug(value: Any) -> str:
    text = value if isinstance(value, str) else _canonical(value)
    slug = re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_") or "empty"
    if len(slug) > MAX_SLUG_CHARS:
        digest = hashlib.sha256(_canonical(value).encode()).hexdigest()[:8]
        slug = f"{slug[:MAX_SLUG_CHARS - 9]}_{digest}"
    return slug
