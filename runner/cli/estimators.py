"""``massgrade estimators [EXPERIMENT.toml]``: every estimator kind, its quantity, hyperparameters and origin."""

from __future__ import annotations

import argparse
import math
import sys

from estimators.presets import presets_of
from estimators.registry import REQUIRED, Kind, installed_kind_names, resolve
from runner.cli.exit_codes import EXIT_BAD_INPUT

#: Width the hyperparameter lines are wrapped to.
LINE_WIDTH = 100


def toml_value(value: object) -> str:
    """``value`` as it is written in an experiment file (tuples as arrays, inf as ``inf``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "(none)"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def describe_kind(kind: Kind) -> list[str]:
    """The lines of one kind: name, quantity, origin, presets, then its hyperparameters with their defaults."""
    presets = ", ".join(sorted(presets_of(kind.name))) or "none"
    head = f"{kind.name}  ({kind.cls.quantity}; {kind.origin}; presets: {presets})"
    params = [f"{name} (required)" if value is REQUIRED else f"{name} = {toml_value(value)}"
              for name, value in kind.hyperparameters().items()]
    lines = [""]
    for item in params:
        if lines[-1] and len(lines[-1]) + len(item) + 6 > LINE_WIDTH:
            lines.append("")
        lines[-1] += ("; " if lines[-1] else "") + item
    return [head, *(f"    {line}" for line in lines if line)]


def listed_kinds(experiment: str | None) -> tuple[list[Kind], list[str]]:
    """Built-in kinds, installed entry points and the import-path kinds of ``experiment`` (if given).

    Returns
    -------
    kinds : list of Kind
        Those that load.
    errors : list of str
        One line for each that does not (an entry point that raises, an import path that does not import),
        and, when every kind loads, the first invalid ``[[estimators]]`` table of ``experiment`` (a preset,
        hyperparameter or mass source that ``massgrade run`` would refuse).
    """
    wanted = {name: "" for name in installed_kind_names()}
    doc = source = None
    if experiment is not None:
        from runner.experiment.schema import read_experiment_document
        from runner.experiment.variants import import_path_kinds

        doc, source, _base = read_experiment_document(experiment)
        wanted.update({kind: f"{where}: " for kind, where in import_path_kinds(doc, source).items()})
    kinds, errors = [], []
    for name, where in wanted.items():
        try:
            kinds.append(resolve(name))
        except ValueError as err:
            errors.append(f"{where}{err}")
    if doc is not None and not errors:
        from runner.experiment import parse_variants

        try:
            parse_variants(doc, source)
        except ValueError as err:
            errors.append(str(err))
    return kinds, errors


def _cmd_estimators(args: argparse.Namespace) -> int:
    kinds, errors = listed_kinds(args.experiment)
    for kind in kinds:
        print("\n".join(describe_kind(kind)))
    for error in errors:
        print(f"massgrade: error: {error}", file=sys.stderr)
    return EXIT_BAD_INPUT if errors else 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``estimators`` to the subcommands."""
    parser = sub.add_parser("estimators", help="list every estimator kind: quantity, hyperparameters with their "
                                               "defaults, where it comes from")
    parser.add_argument("experiment", nargs="?",
                        help="experiment TOML whose import-path kinds (module:Class) to list too")
    parser.set_defaults(func=_cmd_estimators)
