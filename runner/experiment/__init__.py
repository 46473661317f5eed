"""The experiment file: its schema, grids of experiments, estimator files and the built-in experiments.

:mod:`~runner.experiment.configs`: the ``[run]`` and ``[scoring]`` tables
:mod:`~runner.experiment.estimators_file`: the ``--estimators FILE.toml`` of replay and estimate
:mod:`~runner.experiment.grid`: grid axes: one document, the product of its axes, many experiments
:mod:`~runner.experiment.schema`: the experiment: what to simulate, how to sense it, what to estimate
:mod:`~runner.experiment.variants`: the ``[[estimators]]`` tables, presets expanded
"""

from runner.experiment.configs import RunConfig, ScoringConfig
from runner.experiment.estimators_file import read_estimators
from runner.experiment.grid import expand_grid, load_grid, run_name, with_value
from runner.experiment.schema import (
    TOP_KEYS, Experiment, ExperimentError, default_experiment_text, load_experiment, parse_experiment,
    read_experiment_document,
)
from runner.experiment.variants import expand_presets, import_path_kinds, parse_variants

__all__ = [
    "TOP_KEYS", "Experiment", "ExperimentError", "RunConfig", "ScoringConfig", "default_experiment_text", "expand_grid",
    "expand_presets", "import_path_kinds", "load_experiment", "load_grid", "parse_experiment", "parse_variants",
    "read_estimators", "read_experiment_document", "run_name", "with_value",
]
