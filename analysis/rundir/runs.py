"""Read and write a run directory's tables: the truck table, the summary; write the step chunks.

The layout and its names are :mod:`analysis.rundir.layout`'s; the JSON
records (manifest, run, experiment) are :mod:`analysis.rundir.records`'; the
step chunks' layout and their pruned reads, in truck groups, :mod:`analysis.rundir.steps`'.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pyarrow as pa

from analysis.rundir.layout import STEPS_DIR, SUMMARY_FILE, TRIP_COLUMN, TRUCKS_FILE, chunk_name
from analysis.rundir.records import refuse_corrupt
from analysis.rundir.steps import by_truck
from sumo_net.files import write_parquet
from sumo_net.fleet import trip_vehicle_id


def read_trucks(run_dir: Path) -> pd.DataFrame:
    """The run's truck table: one row per trip (``truck_id``, ``trip``, ``vehicle_id`` = the trip's id, ...).

    A run recorded before trips existed has no ``trip`` column: every row is trip 0.  ``vehicle_id``
    is the id :func:`analysis.rundir.read_steps` gives the trip's rows.
    """
    path = Path(run_dir) / TRUCKS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found (is {run_dir} a massgrade run directory?)")
    with refuse_corrupt(path):
        trucks = pd.read_parquet(path, page_checksum_verification=True)
    if TRIP_COLUMN not in trucks.columns:
        trucks[TRIP_COLUMN] = 0
    if "vehicle_id" not in trucks.columns:
        trucks["vehicle_id"] = [trip_vehicle_id(t, k) for t, k in zip(trucks["truck_id"], trucks[TRIP_COLUMN])]
    return trucks


def write_trucks(run_dir: str | Path, table: pa.Table) -> Path:
    """Write the run's truck table (``trucks.parquet``, atomically, page checksums)."""
    return write_parquet(Path(run_dir) / TRUCKS_FILE, table, write_page_checksum=True)


def _categorical(table: pa.Table) -> list[str]:
    """The dictionary- and string-typed columns (truck, edge): the only ones parquet's dictionary encoding helps.

    Trying it on the numeric columns (which then fall back to plain encoding) takes most of a write's time.
    """
    return [f.name for f in table.schema
            if pa.types.is_dictionary(f.type) or pa.types.is_string(f.type) or pa.types.is_large_string(f.type)]


def write_chunk(run_dir: str | Path, index: int, table: pa.Table) -> str:
    """Write the ``index``-th step chunk (``steps/part-NNNNN.parquet``, atomically), sorted by truck in row groups
    of whole trucks (:func:`analysis.rundir.steps.by_truck`); its name.

    Only the categorical columns are dictionary-encoded (:func:`_categorical`); the numeric ones are
    written plain.  A chunk is part of the run once the manifest lists it
    (:func:`analysis.rundir.records.write_manifest`).
    """
    name = chunk_name(index)
    table, row_groups = by_truck(table)
    write_parquet(Path(run_dir) / STEPS_DIR / name, table, row_groups, use_dictionary=_categorical(table),
                  write_page_checksum=True)
    return name


def write_summary(directory: str | Path, summary: pd.DataFrame) -> Path:
    """Write a run's (or a batch's pooled) summary table, ``summary.parquet``, atomically, without index."""
    return write_parquet(Path(directory) / SUMMARY_FILE, pa.Table.from_pandas(summary, preserve_index=False))


def load_summary(directory: str | Path) -> pd.DataFrame:
    """The ``summary.parquet`` of a finished run or batch directory, as written (a ``trip`` 0 column added when
    it was written before trips existed).

    Raises
    ------
    FileNotFoundError
        No ``summary.parquet`` in ``directory`` (not a finished run or batch).
    """
    path = Path(directory) / SUMMARY_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found ({directory} holds no results: not a finished massgrade run "
                                f"or batch directory)")
    with refuse_corrupt(path):
        summary = pd.read_parquet(path)
    if TRIP_COLUMN not in summary.columns and "truck_id" in summary.columns:
        summary.insert(summary.columns.get_loc("truck_id") + 1, TRIP_COLUMN, 0)
    return summary
