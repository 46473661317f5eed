"""The analysis subcommands; each module's ``register(subparsers)`` adds its own."""

from __future__ import annotations

import argparse

from analysis.cli import (compare as cli_compare, conditions as cli_conditions, gradmap as cli_gradmap, map as cli_map,
                          report as cli_report, scores as cli_scores)

#: Modules whose ``register`` adds an analysis subcommand, in the order of ``massgrade --help``.
COMMAND_MODULES = (cli_map, cli_gradmap, cli_conditions, cli_scores, cli_compare, cli_report)


def register(sub: argparse._SubParsersAction) -> None:
    """Add every analysis subcommand to ``sub``."""
    for module in COMMAND_MODULES:
        module.register(sub)
