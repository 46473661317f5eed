"""Property-based fuzzing of the readers: arbitrary values per key, one property for every reader.

The property (:func:`valid_or_named_error`): reading gives a valid object, or
a :class:`ValueError` (the project's ExperimentError, LogError and
SchemaVersionError are ValueErrors) whose message is one line naming the
file, a key that was changed and its value — never another exception.

A document is fuzzed by :func:`mutations`: one to three changes, each
setting a key (a known key of the reader, or an unknown one) to an arbitrary
value of :data:`VALUES` — NaN, ±inf, huge and tiny numbers, big integers,
empty and odd strings, booleans, dates and times (TOML has them), arrays and
tables of those — or deleting it.  Where the value is a table or an array,
the message may name one of its elements instead.

Each reader's test runs :data:`FAST_EXAMPLES` examples in ``make test`` and
:data:`SLOW_EXAMPLES` in the ``slow``-marked variant (:func:`budgets`), with
no example database (nothing is written into the repository).
"""

from __future__ import annotations

import copy
import datetime
import math
import re
from collections.abc import Callable, Sequence
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

#: Examples per reader in ``make test`` and in the ``slow`` tests.
FAST_EXAMPLES = 300
SLOW_EXAMPLES = 10_000
#: How a reader says that a table lacks a required key (the key in quotes).
_MISSING_KEY = re.compile(r"missing (?:\w+ )?key '([^']*)'")
#: A mutation that removes the key instead of setting it.
DELETE = object()

_SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 1e-300, 0.0, -0.0, -1.0, 1e18]
_SPECIAL_INTS = [0, -1, 1, 2, 2**31, 2**63, 2**64, -(2**63), 10**30]
_SPECIAL_TEXT = ["", " ", "nan", "inf", "1e999", "default", "a b", "../x", "é", "\x00", "\n", "true", "[]"]

SCALARS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(_SPECIAL_FLOATS),
    st.integers(),
    st.sampled_from(_SPECIAL_INTS),
    st.booleans(),
    st.text(max_size=10),
    st.sampled_from(_SPECIAL_TEXT),
    st.datetimes(min_value=datetime.datetime(1900, 1, 1), max_value=datetime.datetime(2100, 1, 1)).map(
        lambda moment: moment.replace(fold=0)),  # TOML has no fold

    st.dates(),
    st.times().map(lambda clock: clock.replace(fold=0)),
)
#: Any value a TOML document can hold (tomllib's types), biased to the awkward ones.
VALUES = st.recursive(
    SCALARS,
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=6,
)


def budgets() -> list:
    """The two example budgets of a reader's test: fast (``make test``) and slow (``slow`` and ``long``)."""
    slow = pytest.param(SLOW_EXAMPLES, id="slow", marks=[pytest.mark.slow, pytest.mark.long])
    return [pytest.param(FAST_EXAMPLES, id="fast"), slow]


def run_property(budget: int, strategy: st.SearchStrategy, check: Callable[[Any], None]) -> None:
    """Run ``check`` on ``budget`` examples of ``strategy`` (no database, no deadline).

    The ``make test`` budget draws the same examples on every run (derandomized: CI cannot fail by the luck of
    the draw); the long budget draws afresh, to find what the fixed set does not.
    """

    @settings(max_examples=budget, database=None, deadline=None, derandomize=budget == FAST_EXAMPLES,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])
    @given(strategy)
    def examples(example):
        check(example)

    examples()


def mutations(paths: Sequence[tuple], max_changes: int = 3) -> st.SearchStrategy:
    """One to ``max_changes`` (path, value) changes, each path one of ``paths`` or below an unknown key."""
    unknown = st.tuples(st.sampled_from(paths), st.text(min_size=1, max_size=8)).map(lambda p: (*p[0][:-1], p[1]))
    path = st.one_of(st.sampled_from(paths), unknown)
    value = st.one_of(VALUES, st.just(DELETE))
    return st.lists(st.tuples(path, value), min_size=1, max_size=max_changes)


def apply(document: dict, changes: Sequence[tuple[tuple, Any]]) -> dict:
    """A deep copy of ``document`` with the changes made (tables created along a path as needed)."""
    document = copy.deepcopy(document)
    for path, value in changes:
        node = document
        for part in path[:-1]:
            if isinstance(part, int):
                if not (isinstance(node, list) and part < len(node)):
                    break
                node = node[part]
            else:
                if not isinstance(node, dict) or (part in node and not isinstance(node[part], (dict, list))):
                    break  # a value an earlier change set stays as it is
                node = node.setdefault(part, {})
        else:
            if isinstance(node, dict) and not isinstance(path[-1], int):
                if value is DELETE:
                    node.pop(path[-1], None)
                else:
                    node[path[-1]] = copy.deepcopy(value)
    return document


def renderings(value: Any) -> set[str]:
    """The ways a message may write ``value`` or, for an array or table, one of its elements or keys."""
    if isinstance(value, dict):
        return {repr(value)} | {repr(k) for k in value} | {str(k) for k in value} | \
            {r for v in value.values() for r in renderings(v)}
    if isinstance(value, (list, tuple)):
        return {repr(value), repr(tuple(value))} | {r for v in value for r in renderings(v)}
    out = {repr(value), str(value)}
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        out |= {f"{value:g}", repr(float(value)) if abs(value) < 1e308 else repr(value)}
    return out


def valid_or_named_error(read: Callable[[], Any], source: str | tuple[str, ...], changes: Sequence[tuple[tuple, Any]],
                         error: type[Exception] = ValueError, document: dict | None = None) -> Any:
    """``read()``'s result, or None after checking that its ``error`` names ``source``, a changed key and its value.

    ``source`` may be a tuple of the names that each identify the input.
    A change that deleted a key is named by its key alone; a change whose
    value is a table or an array by its key and any of its elements.  Given
    the changed ``document`` that was read, a change that made a table lacking
    a required key (setting one key of a table the document did not have) is
    named by the table's name and ``missing ... key '<k>'`` for a key ``<k>``
    that the table at the changed path really lacks.
    Any exception other than ``error`` propagates (the property fails).
    """
    try:
        return read()
    except error as err:
        message = str(err)
        assert "\n" not in message.strip(), f"not one line: {message!r}"
        sources = (source,) if isinstance(source, str) else source
        assert any(name in message for name in sources), f"does not name the file {source!r}: {message!r}"
        named = [path for path, value in changes
                 if _names(message, path, value) or _names_missing_key(message, path, document)]
        assert named, f"names no changed key with its value ({[(p, v) for p, v in changes]!r}): {message!r}"
        return None


def _names(message: str, path: tuple, value: Any) -> bool:
    keys = [str(part) for part in path if not isinstance(part, int)][-2:]
    if not any(key in message or repr(key)[1:-1] in message for key in keys):
        return False
    if value is DELETE or any(r in message for r in renderings(value)):
        return True
    return isinstance(value, (dict, list)) and "missing" in message  # a table lacking a required key


def _names_missing_key(message: str, path: tuple, document: dict | None) -> bool:
    """The message names the table at ``path[:-1]`` of ``document`` and a required key that table lacks."""
    if document is None or len(path) < 2 or isinstance(path[-2], int) or path[-2] not in message:
        return False
    table = document
    try:
        for part in path[:-1]:
            table = table[part]
    except (KeyError, IndexError, TypeError):
        return False
    missing = _MISSING_KEY.search(message)
    return isinstance(table, dict) and missing is not None and missing.group(1) not in table


def key_paths(table: dict, prefix: tuple = ()) -> list[tuple]:
    """Every key path of a parsed document (into tables and arrays of tables)."""
    paths = []
    for key, value in table.items():
        paths.append((*prefix, key))
        if isinstance(value, dict):
            paths += key_paths(value, (*prefix, key))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for i, element in enumerate(value):
                paths += key_paths(element, (*prefix, key, i))
    return paths


def toml_text(document: dict) -> str:
    """``document`` written as TOML (top-level keys, then one ``[table]`` per table; arrays of tables inline)."""
    lines = [f"{_key(k)} = {_toml_value(v)}" for k, v in document.items() if not isinstance(v, dict)]
    for key, value in document.items():
        if isinstance(value, dict):
            lines.append(f"[{_key(key)}]")
            lines += [f"{_key(k)} = {_toml_value(v)}" for k, v in value.items()]
    return "\n".join(lines) + "\n"


def _key(key: str) -> str:
    return key if key and all(c.isascii() and (c.isalnum() or c in "_-") for c in key) else _string(key)


def _string(text: str) -> str:
    escaped = "".join(c if c.isprintable() and c not in '"\\' else f"\\U{ord(c):08x}" for c in text)
    return f'"{escaped}"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (datetime.datetime, datetime.date, datetime.time)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML for {value!r}")
