"""The ``massgrade`` command line.

::

    massgrade run [EXPERIMENT.toml] [--out DIR] [--quiet] [--resume]
    massgrade summary RUN_DIR
    massgrade init [DIR] [--force]
    massgrade batch [EXPERIMENT.toml ...] --out DIR [--workers N] [--scheduler ADDRESS] [--seeds N ...]
    massgrade replay RUN_DIR [--estimators FILE.toml] [--out DIR]
    massgrade budget RUN_DIR [--estimator NAME ...] [--source NAME ...] [--out DIR] [--workers N]
    massgrade estimate LOG --vehicle VEHICLE.toml --out DIR [--estimators FILE.toml]
    massgrade estimators [EXPERIMENT.toml]
    massgrade net build [--spec FILE.toml] [--seed N] [--trucks N] --out DIR
    massgrade net show DIR [--out PNG_DIR]
    massgrade map RUN_DIR [--estimator NAME ...] [--metric NAME] [--quantity slope|mass] [--out DIR]
    massgrade conditions RUN_DIR [--estimator NAME ...] [--out DIR]
    massgrade scores RUN_DIR [--estimator NAME ...] [--metric NAME ...] [--out DIR]
    massgrade compare RUN_DIR [RUN_DIR ...] [--estimator NAME ...] [--metric NAME ...] [--reference NAME] [--out DIR]
    massgrade report RUN_DIR [--out DIR]
    massgrade paper [--out DIR] [--workers N] [--cases CASE ...]

Every command exits 0 on success, 2 on bad input (the message names the file,
key and value), 130 when a run was stopped by Ctrl-C or SIGTERM (the chunks
recorded until then stay readable).
"""

from __future__ import annotations

import argparse
import sys

from analysis import cli as analysis_cli
from runner.cli import (batch as cli_batch, budget as cli_budget, estimators as cli_estimators, init as cli_init,
                        logs as cli_logs, paper as cli_paper, run as cli_run)
from runner.cli.exit_codes import EXIT_BAD_INPUT, EXIT_INTERRUPTED
from runner.experiment.schema import ExperimentError
from runner.sim.slots import FleetFullError
from sumo_net import cli as net_cli

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERRUPTED", "build_parser", "main"]

#: Modules whose ``register(subparsers)`` adds their subcommands, in the order of ``massgrade --help``.
COMMAND_MODULES = (cli_init, cli_run, cli_batch, cli_logs, cli_budget, cli_estimators, net_cli, analysis_cli, cli_paper)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``massgrade``."""
    parser = argparse.ArgumentParser(
        prog="massgrade", description="Evaluate truck mass and road-slope estimators fleet-wide on SUMO."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``massgrade`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ExperimentError, ValueError, FileNotFoundError, FleetFullError) as err:
        print(f"massgrade: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
