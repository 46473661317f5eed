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

Every command exits 0 on success; 2 on bad input, with one line naming the
file, key and value (a bad option too: :class:`sumo_net.arguments.OneLineParser`);
130 when stopped by Ctrl-C or SIGTERM (the chunks a run recorded until then stay
readable); 1 when the machine fails it (a disk full or read-only: one line
naming the path) or on an unexpected internal error: one line saying what
failed and the path of a log file with the full traceback
(``massgrade-error.log`` in the run directory, or a temporary file when the
command has none).  No traceback reaches the terminal.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import traceback
from pathlib import Path

from analysis import cli as analysis_cli
from runner.cli import (batch as cli_batch, budget as cli_budget, estimators as cli_estimators, init as cli_init,
                        logs as cli_logs, paper as cli_paper, run as cli_run)
from runner.cli.exit_codes import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED
from runner.experiment.schema import ExperimentError
from runner.sim.slots import FleetFullError
from sumo_net import cli as net_cli
from sumo_net.arguments import OneLineParser
from sumo_net.files import write_text_atomic

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "build_parser", "main"]
#: The file, in the run directory (or a temporary folder), that holds an internal error's traceback.
ERROR_LOG = "massgrade-error.log"

#: Modules whose ``register(subparsers)`` adds their subcommands, in the order of ``massgrade --help``.
COMMAND_MODULES = (cli_init, cli_run, cli_batch, cli_logs, cli_budget, cli_estimators, net_cli, analysis_cli, cli_paper)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``massgrade``."""
    parser = OneLineParser(prog="massgrade",
                           description="Evaluate truck mass and road-slope estimators fleet-wide on SUMO.")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def _run_directory(args: argparse.Namespace) -> Path | None:
    """The command's existing output or run directory, if any (where the error log goes)."""
    for name in ("out", "run_dir"):
        value = getattr(args, name, None)
        if isinstance(value, str) and Path(value).is_dir():
            return Path(value)
    return None


def write_error_log(args: argparse.Namespace, error: BaseException) -> Path:
    """Write the command line and ``error``'s full traceback to :data:`ERROR_LOG`; its path.

    The log goes into the command's run directory when it has one, else into
    a new temporary file.
    """
    text = f"massgrade {' '.join(sys.argv[1:])}\n\n" + "".join(traceback.format_exception(error))
    folder = _run_directory(args)
    if folder is not None:
        try:
            return write_text_atomic(folder / ERROR_LOG, text)
        except OSError:
            pass  # a read-only or full run directory: the temporary folder below
    handle, name = tempfile.mkstemp(prefix="massgrade-error-", suffix=".log")
    with open(handle, "w", encoding="utf-8") as file:
        file.write(text)
    return Path(name)


def _machine_failure(err: OSError) -> str:
    """One line for an OSError: what failed on which path (disk full, read-only, no permission, ...)."""
    paths = " -> ".join(str(p) for p in (err.filename, err.filename2) if p is not None)
    return f"{paths}: {err.strerror or err}" if paths else str(err)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``massgrade`` console script; the exit code (module docstring)."""
    args = build_parser().parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        return args.func(args)
    except (ExperimentError, ValueError, FileNotFoundError, FleetFullError) as err:
        print(f"massgrade: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("massgrade: stopped by Ctrl-C or SIGTERM", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as err:
        print(f"massgrade: error: {_machine_failure(err)}", file=sys.stderr)
        return EXIT_FAILED
    except Exception as err:
        log = write_error_log(args, err)
        what = str(err).splitlines()[0] if str(err) else ""
        print(f"massgrade: internal error in '{args.command}': {type(err).__name__}: {what} "
              f"(full traceback in {log})", file=sys.stderr)
        return EXIT_FAILED
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
