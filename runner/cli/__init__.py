"""The massgrade command line: one module per command group, assembled in main.

:mod:`~runner.cli.batch`: ``massgrade batch``
:mod:`~runner.cli.budget`: ``massgrade budget``
:mod:`~runner.cli.estimators`: ``massgrade estimators``: every kind, its quantity, hyperparameters and origin
:mod:`~runner.cli.exit_codes`: the command line's exit codes
:mod:`~runner.cli.init`: ``massgrade init``: the built-in default experiment, commented
:mod:`~runner.cli.logs`: ``massgrade replay`` and ``massgrade estimate``
:mod:`~runner.cli.main`: the parser and ``main``, one module per command group
:mod:`~runner.cli.paper`: ``massgrade paper``
:mod:`~runner.cli.run`: ``massgrade run`` and ``massgrade summary``
"""

from runner.cli.exit_codes import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED
from runner.cli.init import INIT_FILE, write_default_experiment
from runner.cli.main import ERROR_LOG, build_parser, main

__all__ = [
    "ERROR_LOG", "EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERRUPTED", "INIT_FILE", "build_parser", "main",
    "write_default_experiment",
]
