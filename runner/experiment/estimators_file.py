"""The ``--estimators FILE.toml`` of ``massgrade replay`` and ``massgrade estimate``.

The file holds ``[[estimators]]`` tables in the experiment-file syntax
(name, kind, preset, params, mass_source; :mod:`runner.experiment.variants`)
and is checked exactly like an experiment file; a whole experiment file is
accepted too, and only its ``[[estimators]]`` are used::

    [[estimators]]
    name = "mffrls"
    kind = "mffrls"

    [[estimators]]
    name = "mffrls_c500"
    kind = "mffrls"
    params = { huber_c = 500.0 }

    [[estimators]]
    name = "imm_ckf_tuned"
    kind = "imm_ckf"
    preset = "tuned"
"""

from __future__ import annotations

from pathlib import Path

from estimators.bank import VariantSpec
from runner.experiment.schema import ExperimentError, parse_experiment
from sumo_net.files import read_toml


def read_estimators(path: str | Path) -> list[VariantSpec]:
    """The validated ``[[estimators]]`` variants of a TOML file.

    Raises
    ------
    FileNotFoundError
        No such file.
    ExperimentError
        Not valid TOML, no ``[[estimators]]`` table, or an invalid variant or
        key (the message names the file, the table and the value).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"estimators file not found: {path}")
    try:
        document = read_toml(path)
    except ValueError as err:
        raise ExperimentError(str(err)) from None
    if "estimators" not in document:
        raise ExperimentError(f"{path}: no [[estimators]] tables (each needs name and kind, "
                              "e.g. [[estimators]] name = \"mffrls\" kind = \"mffrls\")")
    return parse_experiment(document, str(path), path.parent).estimators
