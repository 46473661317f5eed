"""Experiments: one TOML file says what to simulate, how to sense it, what to estimate.

Layout of an experiment file (every table optional; see
``runner/experiment/builtin/default.toml`` for the built-in default)::

    name = "default"          # names the run
    seed = 1                  # seeds fleet, SUMO, sensors and faults

    [run]                     # RunConfig
    [network]                 # spec = "default" | "path/to/spec.toml"  (sumo_net.NetworkSpec),
                              # or net = "own.net.xml" + routes = {name = [edges]} (sumo_net.user_scenario)
    [fleet]                   # sumo_net.FleetSpec
    [driver]                  # runner.truck.driver.DriverExcitation
    [sensors]                 # runner.truck.sensor_config.SensorConfig (preset = ... and overrides)
    [[faults]]                # runner.truck.faults.FaultSpec, one table per fault
    [[estimators]]            # estimators.bank.VariantSpec, one table per variant (runner.experiment.variants)
    [estimation]              # EstimationConfig: grade_map = "grade_map.parquet" (a prior for map-aided kinds)
    [scoring]                 # ScoringConfig

Every key is checked: an unknown key, a wrong type or an out-of-range value
raises :class:`ExperimentError` naming the file, the table, the key and the
value.  The ``faults`` key may also be the string ``"paper"``, the paper's
outlier and noise-burst cases.

A file may also hold a ``[grid]`` table of axes that expand into many
experiments (:mod:`runner.experiment.grid`); such a file is read with
:func:`read_experiment_document` and expanded there, while
:func:`load_experiment` and :func:`parse_experiment` take one experiment only.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from estimators.bank import VariantSpec
from runner.experiment.configs import EstimationConfig, RunConfig, ScoringConfig, config_from_table
from runner.experiment.variants import expand_presets, parse_variants
from runner.truck.driver import DriverExcitation
from runner.truck.faults import FaultSpec, paper_faults
from runner.truck.sensor_config import SensorConfig
from sumo_net.arguments import MAX_SEED
from sumo_net.files import read_toml
from sumo_net.fleet_spec import FleetSpec
from sumo_net.spec import NetworkSpec
from sumo_net.user_scenario import UserNetworkSpec

#: Top-level keys of one experiment.
TOP_KEYS = {"name", "seed", "run", "network", "fleet", "driver", "sensors", "faults", "estimators", "estimation",
            "scoring"}
#: The table of grid axes (expanded by :mod:`runner.experiment.grid`, not part of one experiment).
GRID_TABLE = "grid"


class ExperimentError(ValueError):
    """An experiment file is invalid; the message names file, key and value."""


@dataclass(frozen=True)
class Experiment:
    """A validated experiment.

    Attributes
    ----------
    name : str
    seed : int
    run : RunConfig
    network : NetworkSpec or UserNetworkSpec
        A designed network (``[network] spec``) or a user's ``.net.xml``
        (``[network] net`` and ``routes``, :mod:`sumo_net.user_scenario`).
    network_source : str
        ``"default"``, the path of the network spec file or of the user's net.
    fleet : FleetSpec
    driver : DriverExcitation
    sensors : SensorConfig
    faults : list of FaultSpec
    estimators : list of VariantSpec
    estimation : EstimationConfig
        ``grade_map`` resolved to an absolute path (checked to be a grade map).
    scoring : ScoringConfig
    source : str
        Where the experiment came from (file path or ``"<built-in default>"``).
    document : dict
        The parsed TOML, as given (kept for the run's copy and its id).
    grid_point : dict
        Dotted key -> value of the grid axes this experiment is a point of
        (empty outside a grid; see :mod:`runner.experiment.grid`).
    """

    name: str
    seed: int
    run: RunConfig
    network: NetworkSpec | UserNetworkSpec
    network_source: str
    fleet: FleetSpec
    driver: DriverExcitation
    sensors: SensorConfig
    faults: list[FaultSpec]
    estimators: list[VariantSpec]
    estimation: EstimationConfig
    scoring: ScoringConfig
    source: str
    document: dict = field(repr=False)
    grid_point: dict = field(default_factory=dict)

    @property
    def frame_signals(self) -> frozenset[str]:
        """The frame signals the run gives its estimators: its sensors' channels, and the grade map's if any."""
        return self.sensors.frame_signals(grade_map=bool(self.estimation.grade_map))

    @property
    def run_id(self) -> str:
        """Content hash of the document with its presets expanded: same experiment and seed, same id.

        A variant spelled by ``preset`` or by the preset's keys in ``params``
        gives the same id (:func:`runner.experiment.variants.expand_presets`).
        """
        blob = json.dumps(expand_presets(self.document), sort_keys=True, default=str).encode()
        return f"{self.name}-{hashlib.sha256(blob).hexdigest()[:10]}"

    @property
    def config_hash(self) -> str:
        """SHA-256 (hex) of the resolved configuration, what a batch compares to skip a run.

        It covers the validated values (defaults filled in, the network spec
        file's content or the user's net file's hash, the faults ``"paper"``
        stands for) rather than the text, so an edit that changes what runs
        changes the hash, and one that only spells the same thing differently
        does not.
        """
        resolved = {
            "name": self.name,
            "seed": self.seed,
            "run": dataclasses.asdict(self.run),
            "network": {k: v for k, v in dataclasses.asdict(self.network).items() if k not in ("source", "net_file")},
            "fleet": dataclasses.asdict(self.fleet),
            "driver": dataclasses.asdict(self.driver),
            "sensors": dataclasses.asdict(self.sensors),
            "faults": [dataclasses.asdict(f) for f in self.faults],
            "estimators": [v.settings() for v in self.estimators],
            "scoring": dataclasses.asdict(self.scoring),
        }
        if self.estimation.grade_map:  # absent without a map: the hashes of earlier runs stay what they were
            digest = hashlib.sha256(Path(self.estimation.grade_map).read_bytes()).hexdigest()
            resolved["estimation"] = {"grade_map_sha256": digest}
        return hashlib.sha256(json.dumps(resolved, sort_keys=True, default=str).encode()).hexdigest()


def _table(doc: dict, key: str, source: str) -> dict:
    value = doc.get(key, {})
    if not isinstance(value, dict):
        raise ExperimentError(f"{source}: [{key}] must be a table, got {value!r}")
    return value


def _network(doc: dict, source: str, base: Path) -> tuple[NetworkSpec | UserNetworkSpec, str]:
    table = _table(doc, "network", source)
    if "net" in table:
        try:
            network = UserNetworkSpec.validate(table, source, base)
        except FileNotFoundError as err:
            raise ExperimentError(str(err)) from None
        return network, str(network.net_file)
    unknown = sorted(set(table) - {"spec"})
    if unknown:
        raise ExperimentError(f"{source}: [network] unknown key {unknown[0]!r} (= {table[unknown[0]]!r}; "
                              "allowed: spec, or net and routes for your own .net.xml)")
    spec = table.get("spec", "default")
    if not isinstance(spec, str):
        raise ExperimentError(f"{source}: [network] spec = {spec!r} must be 'default' or a file path")
    if spec == "default":
        return NetworkSpec.default(), "default"
    path = (base / spec).resolve()
    if not path.is_file():
        raise ExperimentError(f"{source}: [network] spec = {spec!r}: file not found ({path})")
    return NetworkSpec.from_toml(path), str(path)


def _faults(doc: dict, source: str) -> list[FaultSpec]:
    value = doc.get("faults", [])
    if value == "paper":
        return paper_faults()
    if not isinstance(value, list):
        raise ExperimentError(f"{source}: faults = {value!r} must be 'paper' or an array of [[faults]] tables")
    return [FaultSpec.from_dict(t, f"{source}: [[faults]] #{i + 1}") for i, t in enumerate(value)]


def _estimation(doc: dict, source: str, base: Path) -> EstimationConfig:
    """``[estimation]``, its grade map resolved against ``base`` and read with every check."""
    from analysis.gradmap import read_grade_map

    config = config_from_table(EstimationConfig, _table(doc, "estimation", source), source, "[estimation]")
    if not config.grade_map:
        return config
    path = (base / config.grade_map).resolve()
    try:
        read_grade_map(path)
    except (FileNotFoundError, ValueError) as err:
        raise ExperimentError(f"{source}: [estimation] grade_map = {config.grade_map!r}: {err}") from None
    return dataclasses.replace(config, grade_map=str(path))


def parse_experiment(doc: dict, source: str, base: Path) -> Experiment:
    """Validate a parsed experiment document.

    Parameters
    ----------
    doc : dict
        The parsed TOML.
    source : str
        Its file name, for messages.
    base : Path
        Folder that relative paths in the document are resolved against.

    Raises
    ------
    ExperimentError
        Anything invalid; the message names ``source``, table, key and value.
    """
    if GRID_TABLE in doc:
        raise ExperimentError(
            f"{source}: has a [{GRID_TABLE}] of axes, so it is many experiments: "
            "run it with `massgrade batch`, or expand it with runner.experiment.grid.expand_grid"
        )
    for key in doc:
        if key not in TOP_KEYS:
            raise ExperimentError(
                f"{source}: unknown top-level key {key!r} (= {doc[key]!r}; allowed: {', '.join(sorted(TOP_KEYS))})"
            )
    name = doc.get("name", "experiment")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ "):
        raise ExperimentError(f"{source}: name = {name!r} must be a non-empty word (no spaces or slashes)")
    seed = doc.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ExperimentError(f"{source}: seed = {seed!r} must be a non-negative integer (at most {MAX_SEED})")
    try:
        network, network_source = _network(doc, source, base)
        return Experiment(
            name=name,
            seed=seed,
            run=config_from_table(RunConfig, _table(doc, "run", source), source, "[run]"),
            network=network,
            network_source=network_source,
            fleet=FleetSpec.validate(_table(doc, "fleet", source), f"{source}: [fleet]"),
            driver=config_from_table(DriverExcitation, _table(doc, "driver", source), source, "[driver]"),
            sensors=SensorConfig.from_dict(_table(doc, "sensors", source), f"{source}: [sensors]"),
            faults=_faults(doc, source),
            estimators=parse_variants(doc, source),
            estimation=_estimation(doc, source, base),
            scoring=config_from_table(ScoringConfig, _table(doc, "scoring", source), source, "[scoring]"),
            source=source,
            document=doc,
        )
    except ExperimentError:
        raise
    except ValueError as err:
        message = str(err)
        raise ExperimentError(message if message.startswith(source) else f"{source}: {message}") from None


def default_experiment_text() -> str:
    """The built-in default experiment file, comments included (what ``massgrade init`` writes)."""
    return resources.files("runner.experiment.builtin").joinpath("default.toml").read_text(encoding="utf-8")


def read_experiment_document(path: str | Path | None = None) -> tuple[dict, str, Path]:
    """Read an experiment file's TOML without validating it; ``None`` gives the built-in default.

    Returns
    -------
    doc : dict
        The parsed TOML.
    source : str
        The file name for messages (``"<built-in default experiment>"`` for None).
    base : Path
        The folder relative paths in the file are resolved against.

    Raises
    ------
    FileNotFoundError
        No such file.
    ExperimentError
        The file is not UTF-8 text or not valid TOML.
    """
    if path is None:
        return tomllib.loads(default_experiment_text()), "<built-in default experiment>", Path.cwd()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"experiment file not found: {path}")
    try:
        return read_toml(path), str(path), path.parent
    except ValueError as err:
        raise ExperimentError(str(err)) from None


def load_experiment(path: str | Path | None = None) -> Experiment:
    """Read and validate an experiment file; ``None`` gives the built-in default.

    Raises
    ------
    FileNotFoundError
        No such file.
    ExperimentError
        The file is not valid TOML, not a valid experiment, or a grid of
        experiments (see :func:`runner.experiment.grid.load_grid`).
    """
    return parse_experiment(*read_experiment_document(path))
