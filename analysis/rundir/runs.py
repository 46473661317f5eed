"""Read and write a run directory's tables: the step chunks, the truck table and the summary.

The layout and its names are :mod:`analysis.rundir.layout`'s; the JSON
records (manifest, run, experiment) are :mod:`analysis.rundir.records`'.
Only the chunks listed in the manifest are part of a run, so a run that was
killed still reads cleanly up to its last chunk.

A fleet-scale run does not fit in memory at once (500 trucks for an hour
are 17 M rows; at 50 float columns, 8 bytes each, 7 GB).  Analysis reads it
in **truck groups** (:func:`truck_groups`): whole trucks, in their recorded
order, with at most ``max_rows`` recorded rows per group, each read with
:func:`read_steps` ``(…, trucks=group)``.  Everything scored per truck is
exact per group, and sums over samples add up across groups.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from analysis.rundir.layout import STEPS_DIR, SUMMARY_FILE, TRIP_COLUMN, TRUCKS_FILE, chunk_name
from analysis.rundir.records import read_manifest, refuse_corrupt
from sumo_net.files import write_parquet
from sumo_net.fleet import trip_vehicle_id

#: Recorded rows per truck group (:func:`truck_groups`).  A group's DataFrame takes about
#: 8 bytes × columns × rows (docs/findings/run_directory.md: a few hundred MB for the widest reader).
MAX_ROWS_PER_GROUP = 700_000


def chunk_paths(run_dir: Path) -> list[Path]:
    """The completed step chunks, in order."""
    return [Path(run_dir) / STEPS_DIR / name for name in read_manifest(run_dir)["chunks"]]


def read_steps(run_dir: Path, columns: list[str] | None = None, trucks: list[str] | None = None) -> pd.DataFrame:
    """The recorded truck-steps (optionally only some columns, only some trucks) as one DataFrame.

    Rows keep their recorded order (chunk by chunk, row by row), so the
    steps of a subset of trucks are exactly those rows of the whole table.
    ``truck_id`` and ``edge`` come back as pandas categoricals.  In a run
    whose trucks drive several trips, ``truck_id`` names the trip, the unit
    every analysis scores: the truck id for a truck's first trip,
    ``<truck_id>.trip<k>`` for its later ones (the trip's ``vehicle_id`` in
    :func:`read_trucks`).

    Parameters
    ----------
    run_dir : path
    columns : list of str, optional
        Step columns (default: all).
    trucks : list of str, optional
        Truck ids whose rows to read (default: every truck), e.g. one of
        :func:`truck_groups`.
    """
    paths = chunk_paths(run_dir)
    if not paths:
        return pd.DataFrame(columns=columns or [])
    where = None if trucks is None else pc.field("truck_id").isin(pa.array(list(trucks), pa.string()))
    read = columns
    if columns is not None and "truck_id" in columns and TRIP_COLUMN not in columns:
        read = [*columns, TRIP_COLUMN] if TRIP_COLUMN in _schema(paths[0]).names else columns
    tables = [read_chunk(path, columns=read, filters=where) for path in paths]
    steps = pa.concat_tables(tables, promote_options="permissive").to_pandas()
    if TRIP_COLUMN in steps.columns and "truck_id" in steps.columns:
        steps["truck_id"] = trip_ids(steps["truck_id"], steps[TRIP_COLUMN].to_numpy())
    return steps if read is columns else steps.drop(columns=TRIP_COLUMN)


def trip_ids(truck_id: pd.Series, trip: np.ndarray) -> pd.Series:
    """The trip of every row as a categorical: the truck id on its first trip, ``<truck_id>.trip<k>`` after it."""
    if not (trip > 0).any():
        return truck_id
    codes = truck_id.cat.codes.to_numpy().astype(np.int64)
    pairs, inverse = np.unique(codes * (int(trip.max()) + 1) + trip, return_inverse=True)
    names = truck_id.cat.categories
    labels = [trip_vehicle_id(str(names[p // (int(trip.max()) + 1)]), int(p % (int(trip.max()) + 1))) for p in pairs]
    return pd.Series(pd.Categorical.from_codes(inverse.ravel(), labels), index=truck_id.index, name=truck_id.name)


def read_chunk(path: Path, columns: list[str] | None = None, filters=None) -> pa.Table:
    """One step chunk (optionally some columns, rows matching ``filters``), its page checksums verified.

    Raises
    ------
    CorruptFileError
        The chunk is truncated, or a page does not match its checksum (one line naming the file).
    """
    with refuse_corrupt(path):
        return pq.read_table(path, columns=columns, filters=filters, page_checksum_verification=True)


def truck_row_counts(run_dir: Path) -> pd.Series:
    """Recorded rows per truck, indexed by truck id in the order the trucks first appear (reads only ``truck_id``)."""
    counts: dict[str, int] = {}
    for path in chunk_paths(run_dir):
        found = pc.value_counts(read_chunk(path, columns=["truck_id"])["truck_id"])
        values = found.field("values")
        names = (values.dictionary.take(values.indices) if pa.types.is_dictionary(values.type) else values).to_pylist()
        for name, count in zip(names, found.field("counts").to_pylist()):
            counts[name] = counts.get(name, 0) + count
    return pd.Series(counts, dtype=np.int64, name="rows").rename_axis("truck_id")


def partition_trucks(rows: pd.Series, max_rows: int) -> list[list[str]]:
    """Consecutive groups of whole trucks with at most ``max_rows`` rows each (a bigger truck alone in its group).

    Parameters
    ----------
    rows : Series
        Rows per truck (:func:`truck_row_counts`), in the order to keep.
    max_rows : int
        Largest group, rows (≥ 1).

    Raises
    ------
    ValueError
        ``max_rows`` is not a positive integer.
    """
    if not (isinstance(max_rows, (int, np.integer)) and max_rows >= 1):
        raise ValueError(f"max_rows = {max_rows!r} must be an integer >= 1")
    groups: list[list[str]] = []
    size = 0
    for truck, count in rows.items():
        if not groups or size + count > max_rows:
            groups.append([])
            size = 0
        groups[-1].append(str(truck))
        size += int(count)
    return groups if groups and groups[0] else []


def truck_groups(run_dir: Path, max_rows: int | None = None) -> list[list[str]]:
    """The run's trucks in groups of at most ``max_rows`` recorded rows (default :data:`MAX_ROWS_PER_GROUP`).

    :func:`partition_trucks` of :func:`truck_row_counts`; an empty list for a run without recorded steps.
    """
    return partition_trucks(truck_row_counts(run_dir), MAX_ROWS_PER_GROUP if max_rows is None else max_rows)


def step_columns(run_dir: Path) -> list[str]:
    """Names of the recorded step columns (from the first chunk's schema)."""
    paths = chunk_paths(run_dir)
    return _schema(paths[0]).names if paths else []


def _schema(path: Path) -> pa.Schema:
    with refuse_corrupt(path):
        return pq.read_schema(path)


def read_trucks(run_dir: Path) -> pd.DataFrame:
    """The run's truck table: one row per trip (``truck_id``, ``trip``, ``vehicle_id`` = the trip's id, ...).

    A run recorded before trips existed has no ``trip`` column: every row is trip 0.  ``vehicle_id``
    is the id :func:`read_steps` gives the trip's rows.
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
    return write_parquet(Path(run_dir) / TRUCKS_FILE, table, page_checksums=True)


def write_chunk(run_dir: str | Path, index: int, table: pa.Table) -> str:
    """Write the ``index``-th step chunk (``steps/part-NNNNN.parquet``, atomically, page checksums); its name.

    A chunk is part of the run once the manifest lists it
    (:func:`analysis.rundir.records.write_manifest`).
    """
    name = chunk_name(index)
    write_parquet(Path(run_dir) / STEPS_DIR / name, table, page_checksums=True)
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
