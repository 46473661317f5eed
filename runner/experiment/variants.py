"""The ``[[estimators]]`` tables of an experiment: one variant each, presets expanded for the run id.

A table names the variant, its kind, optionally a preset and explicit
``params`` that override the preset's keys::

    [[estimators]]
    name = "imm_ckf_tuned_gate9"
    kind = "imm_ckf"
    preset = "tuned"                       # estimators/presets.py
    params = { gate = [0.0, 9.21] }        # overrides the preset's gate

``kind`` is a built-in kind, an installed entry point or an import path
``"package.module:ClassName"`` (:mod:`estimators.plugins`).
"""

from __future__ import annotations

import copy

from estimators.bank import VariantSpec, default_variants, validate_variants
from estimators.presets import preset_params
from estimators.plugins import is_import_path
from estimators.registry import create, resolve


def parse_variants(doc: dict, source: str) -> list[VariantSpec]:
    """The validated variants of the document's ``[[estimators]]`` (absent: every built-in kind).

    Raises
    ------
    ValueError
        Not an array of tables, an invalid key, a kind that does not resolve,
        an unknown preset for the kind, an invalid hyperparameter or mass source;
        the message names ``source``, the table and the value.
    """
    tables = doc.get("estimators")
    if tables is None:
        return default_variants()
    if not isinstance(tables, list) or not tables:
        raise ValueError(f"{source}: estimators = {tables!r} must be a non-empty array of [[estimators]] tables")
    variants = [VariantSpec.from_dict(t, f"{source}: [[estimators]] #{i + 1}") for i, t in enumerate(tables)]
    for i, variant in enumerate(variants):
        where = f"{source}: [[estimators]] #{i + 1} ({variant.name!r})"
        try:
            resolve(variant.kind)
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None
        try:
            params = variant.resolved_params()
        except ValueError as err:
            raise ValueError(f"{where}: preset = {variant.preset!r}: {err}") from None
        try:
            create(variant.kind, **params)  # checks names and values of the hyperparameters
        except ValueError as err:
            raise ValueError(f"{where}: {err}") from None
    validate_variants(variants, f"{source}: [[estimators]]")
    return variants


def expand_presets(doc: dict) -> dict:
    """A copy of a validated document whose ``[[estimators]]`` presets are expanded into their ``params``.

    Each table with ``preset`` loses that key and gets
    ``params = {**preset hyperparameters, **its own params}``, so a variant
    spelled by preset or by its keys gives the same document (and run id).
    """
    doc = copy.deepcopy(doc)
    for table in doc.get("estimators", []):
        preset = table.pop("preset", None)
        if preset is not None:
            table["params"] = {**preset_params(table["kind"], preset), **table.get("params", {})}
    return doc


def import_path_kinds(doc: dict, source: str) -> dict[str, str]:
    """The kinds the document's ``[[estimators]]`` name by import path, each once, with where the first is named.

    Returns
    -------
    dict
        Kind -> ``"<source>: [[estimators]] #<i> ('<name>')"``, for messages.
    """
    tables = doc.get("estimators", [])
    kinds: dict[str, str] = {}
    for i, table in enumerate(tables if isinstance(tables, list) else []):
        kind = table.get("kind") if isinstance(table, dict) else None
        if isinstance(kind, str) and is_import_path(kind):
            kinds.setdefault(kind, f"{source}: [[estimators]] #{i + 1} ({table.get('name')!r})")
    return kinds
