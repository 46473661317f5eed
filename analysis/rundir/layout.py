"""The names of a run directory: its files and folders, and the columns of its step records.

A run directory holds::

    experiment.json       the experiment as given, its source, run id and seed
    run.json              how the loop ended: steps, wall time, SUMO trouble
    manifest.json         chunks written, status (running / complete / interrupted)
    trucks.parquet        one row per truck: id, class, route, load, true mass, ``vehicle.*`` constants
    steps/part-NNNNN.parquet   one row per truck and recorded step
    summary.parquet       one row per (truck, estimator, quantity)
    scenario/             the SUMO scenario the run drove
    checkpoint/sumo-NNNNN.xml, loop-NNNNN.pkl   the state after chunk NNNNN, for resuming
    replay-<key>/         a replay of the run (itself a run directory)

and, besides, the files of its report (:mod:`analysis.report`).  A batch
directory holds one run directory per run, ``batch.json``, a pooled
``summary.parquet`` with a :data:`RUN_COLUMN` column first, and the dataset
``dataset/{summary,steps}/run=<run>/part-<k>.parquet``.

A step record's columns are the keys (:data:`KEY_COLUMNS`), the truck's
position (:data:`POSITION_COLUMNS`), and prefixed names::

    true.<name>         the simulation's truth          (true_column)
    sensor.<signal>     the sensor frame the estimators saw   (sensor_column)
    fault.<label>       whether that fault was active    (fault_column)
    <variant>.<output>  an estimator variant's output    (estimate_column)

:func:`parse_column` takes a recorded name apart again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

EXPERIMENT_FILE = "experiment.json"
RUN_FILE = "run.json"
MANIFEST_FILE = "manifest.json"
TRUCKS_FILE = "trucks.parquet"
SUMMARY_FILE = "summary.parquet"
STEPS_DIR = "steps"
SCENARIO_DIR = "scenario"
CHECKPOINT_DIR = "checkpoint"
#: Name prefix of a replay's default directory inside the run directory.
REPLAY_PREFIX = "replay-"
#: The file that makes a directory a batch directory.
BATCH_FILE = "batch.json"
#: Folder of a batch directory holding the hive-partitioned dataset.
DATASET_DIR = "dataset"
#: The tables of a batch dataset.
DATASET_TABLES = ("summary", "steps")
#: A batch's run column (pooled summary, ``batch.json``, the dataset's partition key): the run's directory name.
RUN_COLUMN = "run"
#: Glob of the step chunks in ``steps/`` (a temporary ``.part-….tmp-PID`` file does not match).
CHUNK_GLOB = "part-*.parquet"
#: Globs of the SUMO states and the pickled loops in ``checkpoint/`` (:func:`checkpoint_names`).
CHECKPOINT_STATE_GLOB, CHECKPOINT_LOOP_GLOB = "sumo-*.xml", "loop-*.pkl"

#: The step column of the truck's trip number (0 for its first trip).
TRIP_COLUMN = "trip"
#: Columns of every step record: SUMO time (s), truck id, slot of the fleet axis, SUMO edge, trip.
KEY_COLUMNS = ("t_s", "truck_id", "slot", "edge", TRIP_COLUMN)
#: The truck's front in 3-D and its position along the lane, m.
POSITION_COLUMNS = ("x_m", "y_m", "z_m", "lane_pos_m")
#: The columns that identify one scored unit of a summary: a trip of a truck of a run.
UNIT_COLUMNS = ("run_id", "truck_id", TRIP_COLUMN)
TRUE_PREFIX = "true."
SENSOR_PREFIX = "sensor."
FAULT_PREFIX = "fault."
#: Prefix of the estimators' vehicle constants in ``trucks.parquet``.
VEHICLE_PREFIX = "vehicle."
#: In a list of wanted step columns: every recorded fault flag (:func:`expand_faults`).
ALL_FAULTS = FAULT_PREFIX + "*"
#: What :func:`parse_column` tells a prefixed column by.
_PREFIXES = {TRUE_PREFIX: "true", SENSOR_PREFIX: "sensor", FAULT_PREFIX: "fault"}


def chunk_name(index: int) -> str:
    """``part-NNNNN.parquet``: the ``index``-th step chunk (from 0)."""
    return f"part-{index:05d}.parquet"


def chunk_index(name: str) -> int:
    """The index of a step chunk or checkpoint file from its name (``part-00003.parquet`` -> 3)."""
    return int(Path(name).stem.rsplit("-", 1)[1])


def checkpoint_names(chunk: int) -> tuple[str, str]:
    """(SUMO state, pickled loop) file names of the checkpoint taken after chunk ``chunk``."""
    return f"sumo-{chunk:05d}.xml", f"loop-{chunk:05d}.pkl"


def replay_dir_name(key: str) -> str:
    """``replay-<key>``: the default directory of a replay inside its run directory."""
    return f"{REPLAY_PREFIX}{key}"


def dataset_partition(batch_dir: Path, table: str, run: str) -> Path:
    """``batch_dir/dataset/<table>/run=<run>``: a run's partition of a batch dataset table."""
    return Path(batch_dir) / DATASET_DIR / table / f"{RUN_COLUMN}={run}"


def dataset_part_name(index: int) -> str:
    """``part-<index>.parquet``: a file of a dataset partition (a summary is part 0, step chunks in order)."""
    return f"part-{index}.parquet"


def true_column(name: str) -> str:
    """``true.<name>``: a truth column (``name`` with its unit, e.g. ``mass_kg``)."""
    return TRUE_PREFIX + name


def sensor_column(signal: str) -> str:
    """``sensor.<signal>``: a signal or flag of the sensor frame (:data:`estimators.frame.SIGNALS`, ``FLAGS``)."""
    return SENSOR_PREFIX + signal


def fault_column(label: str) -> str:
    """``fault.<label>``: the truth flag of a fault, ``label`` its name or ``<kind>:<signal>``."""
    return FAULT_PREFIX + label


def vehicle_column(name: str) -> str:
    """``vehicle.<name>``: an estimator constant of ``trucks.parquet`` (:data:`estimators.frame.VEHICLE_FIELDS`)."""
    return VEHICLE_PREFIX + name


def estimate_column(variant: str, output: str) -> str:
    """``<variant>.<output>``: an output of an estimator variant (e.g. ``imm_ckf.slope_rad``).

    Raises
    ------
    ValueError
        ``variant`` is ``true``, ``sensor`` or ``fault``: its columns would be
        read as truth, sensor or fault columns.
    """
    if f"{variant}." in _PREFIXES:
        raise ValueError(f"estimator variant name {variant!r} is reserved for the run directory's "
                         f"'{variant}.' columns; give the variant another name")
    return f"{variant}.{output}"


@dataclass(frozen=True)
class RecordedColumn:
    """A step column taken apart: ``kind`` (key, position, true, sensor, fault, estimate, other), ``variant``, ``name``.

    ``name`` is the part after the prefix (the output for an estimate);
    ``variant`` is the estimator variant of an estimate, else None.
    """

    kind: str
    name: str
    variant: str | None = None


def parse_column(column: str) -> RecordedColumn:
    """What a recorded step column is (the inverse of the ``*_column`` functions).

    A name without a dot that is neither a key nor a position is of kind
    ``other`` (no step record written here holds one).
    """
    if column in KEY_COLUMNS:
        return RecordedColumn("key", column)
    if column in POSITION_COLUMNS:
        return RecordedColumn("position", column)
    for prefix, kind in _PREFIXES.items():
        if column.startswith(prefix):
            return RecordedColumn(kind, column[len(prefix):])
    variant, _, output = column.rpartition(".")
    return RecordedColumn("estimate", output, variant) if variant and output else RecordedColumn("other", column)


def estimate_variant(column: str) -> str | None:
    """The estimator variant whose output ``column`` is, or None (not an estimate)."""
    return parse_column(column).variant


def fault_columns(columns: list[str]) -> list[str]:
    """The fault flags among ``columns``, in their order."""
    return [c for c in columns if c.startswith(FAULT_PREFIX)]


def expand_faults(wanted: list[str], recorded: list[str]) -> list[str]:
    """``wanted`` with :data:`ALL_FAULTS` replaced by the fault flags of ``recorded``."""
    return [c for name in wanted for c in (fault_columns(recorded) if name == ALL_FAULTS else [name])]
