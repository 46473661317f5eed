"""The step chunks of a run: their layout on disk, the row-group index, pruned reads and truck groups.

A chunk ``steps/part-NNNNN.parquet`` holds the recorded rows of a span of
simulated time.  :func:`analysis.rundir.write_chunk` (:func:`by_truck`) sorts them
by truck id (a stable sort: each truck's rows stay in time order, a truck's later trips after its
earlier ones) and writes them in row groups of whole trucks, a new row group
starting at the first truck boundary after :data:`ROW_GROUP_ROWS` rows.
Each row group's parquet statistics hold the smallest and the largest truck
id in it, so a reader can tell which row groups hold a truck without reading
them; DuckDB, Polars or Spark see the same statistics.

:class:`StepChunks` parses every chunk's footer once and reads, of every
chunk, only the row groups whose [smallest, largest] truck id meets the
trucks asked for, and only the columns asked for.  A run is analysed in
**truck groups** (:meth:`StepChunks.groups`): consecutive trucks in id order
with at most ``max_rows`` rows each, so that one pass over the groups reads
each row group about once.  Everything scored per truck is exact per group,
and sums over samples add up across groups.  A chunk written before this
layout (rows in time order) reads the same, only without pruning.

Within one recorded step the recorder gathered the rows in slot order, so
(t, slot) is the order they were recorded in (:func:`time_order`).
"""

from __future__ import annotations

import bisect
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from analysis.rundir.layout import STEPS_DIR, TRIP_COLUMN
from analysis.rundir.records import read_manifest, refuse_corrupt
from sumo_net.fleet import trip_vehicle_id

#: Recorded rows per truck group (:meth:`StepChunks.groups`).  A group's DataFrame takes about
#: 8 bytes × columns × rows (docs/findings/run_directory.md: a few hundred MB for the widest reader).
MAX_ROWS_PER_GROUP = 700_000
#: Rows after which a chunk's next truck starts a new row group (:func:`by_truck`).
ROW_GROUP_ROWS = 8192


def chunk_paths(run_dir: Path) -> list[Path]:
    """The completed step chunks, in order."""
    return [Path(run_dir) / STEPS_DIR / name for name in read_manifest(run_dir)["chunks"]]


def read_chunk(path: Path, columns: list[str] | None = None) -> pa.Table:
    """One whole step chunk (optionally some columns), its page checksums verified.

    Raises
    ------
    CorruptFileError
        The chunk is truncated, or a page does not match its checksum (one line naming the file).
    """
    with refuse_corrupt(path):
        return pq.read_table(path, columns=columns, page_checksum_verification=True)


def _chunk_file(path: Path, metadata: pq.FileMetaData) -> pq.ParquetFile:
    """A chunk opened with its parsed footer, verifying page checksums on read."""
    return pq.ParquetFile(path, metadata=metadata, page_checksum_verification=True)


def truck_ranks(truck_id: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """Per row, the rank of its truck id among the chunk's truck ids in sorted order (0 for the first)."""
    ids = truck_id.combine_chunks() if isinstance(truck_id, pa.ChunkedArray) else truck_id
    if not pa.types.is_dictionary(ids.type):
        ids = ids.dictionary_encode()
    names = np.asarray(ids.dictionary.to_pylist(), dtype=object)
    rank_of = np.empty(len(names), dtype=np.int64)
    rank_of[np.argsort(names, kind="stable")] = np.arange(len(names))
    return rank_of[ids.indices.to_numpy(zero_copy_only=False)]


def row_group_sizes(ranks: np.ndarray, target_rows: int = ROW_GROUP_ROWS) -> list[int]:
    """Row-group lengths of rows sorted by truck: a group ends at the first truck boundary at or after
    ``target_rows`` rows, and at the end."""
    boundaries = np.flatnonzero(np.diff(ranks) != 0) + 1
    sizes, start = [], 0
    for end in boundaries:
        if end - start >= target_rows:
            sizes.append(int(end - start))
            start = int(end)
    return [*sizes, int(len(ranks) - start)] if len(ranks) else []


def by_truck(table: pa.Table) -> tuple[pa.Table, list[int] | None]:
    """A chunk's rows in the layout of the module docstring and its row-group lengths (None without ``truck_id``)."""
    if "truck_id" not in table.column_names or not table.num_rows:
        return table, None
    ranks = truck_ranks(table["truck_id"])
    order = np.argsort(ranks, kind="stable")
    return table.take(pa.array(order)), row_group_sizes(ranks[order], ROW_GROUP_ROWS)


def time_order(t_s: np.ndarray, slot: np.ndarray) -> np.ndarray:
    """The permutation that puts a chunk's rows back in recorded order: by time, within a step by slot."""
    return np.lexsort((slot, t_s))


def trip_ids(truck_id: pd.Series, trip: np.ndarray) -> pd.Series:
    """The trip of every row as a categorical: the truck id on its first trip, ``<truck_id>.trip<k>`` after it."""
    if not (trip > 0).any():
        return truck_id
    codes = truck_id.cat.codes.to_numpy().astype(np.int64)
    pairs, inverse = np.unique(codes * (int(trip.max()) + 1) + trip, return_inverse=True)
    names = truck_id.cat.categories
    labels = [trip_vehicle_id(str(names[p // (int(trip.max()) + 1)]), int(p % (int(trip.max()) + 1))) for p in pairs]
    return pd.Series(pd.Categorical.from_codes(inverse.ravel(), labels), index=truck_id.index, name=truck_id.name)


def partition_trucks(rows: pd.Series, max_rows: int) -> list[list[str]]:
    """Consecutive groups of whole trucks with at most ``max_rows`` rows each (a bigger truck alone in its group).

    Parameters
    ----------
    rows : Series
        Rows per truck (:meth:`StepChunks.row_counts`), in the order to keep.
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


def _truck_ranges(metadata: pq.FileMetaData) -> list[tuple[str, str] | None]:
    """Per row group, (smallest, largest) truck id from its statistics; None where there are none."""
    names = metadata.schema.names
    if "truck_id" not in names:
        return [None] * metadata.num_row_groups
    column = names.index("truck_id")
    ranges = []
    for k in range(metadata.num_row_groups):
        stats = metadata.row_group(k).column(column).statistics
        ranges.append((stats.min, stats.max) if stats is not None and stats.has_min_max else None)
    return ranges


def _meets(trucks: list[str], extent: tuple[str, str] | None) -> bool:
    """Whether a row group of truck ids in ``extent`` = (smallest, largest) can hold one of the sorted ``trucks``."""
    if extent is None:
        return True
    k = bisect.bisect_left(trucks, extent[0])
    return k < len(trucks) and trucks[k] <= extent[1]


class StepChunks:
    """A run's step chunks with their row-group index (module docstring): footers parsed once, reads pruned.

    Parameters
    ----------
    run_dir : path
        A run directory; its chunks are those ``manifest.json`` lists.

    Raises
    ------
    FileNotFoundError
        No ``manifest.json`` (the message names it).
    """

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        self.paths = chunk_paths(self.run_dir)
        self._metadata = []
        for path in self.paths:
            with refuse_corrupt(path):
                self._metadata.append(pq.read_metadata(path))
        self._ranges = [_truck_ranges(metadata) for metadata in self._metadata]

    @property
    def columns(self) -> list[str]:
        """Names of the recorded step columns (the first chunk's schema); empty without chunks."""
        return self._metadata[0].schema.to_arrow_schema().names if self._metadata else []

    def row_groups(self, trucks: list[str] | None = None) -> list[list[int]]:
        """Per chunk, the row groups that can hold one of ``trucks`` (all of them when ``trucks`` is None)."""
        wanted = None if trucks is None else sorted(map(str, trucks))
        return [[k for k, extent in enumerate(ranges) if wanted is None or _meets(wanted, extent)]
                for ranges in self._ranges]

    def read_table(self, columns: list[str] | None = None, trucks: list[str] | None = None) -> pa.Table:
        """The rows of ``trucks`` (default all), ``columns`` (default all), chunk by chunk, as one Arrow table.

        Of each chunk only the row groups that can hold one of the trucks are
        read; rows of other trucks in them are dropped.
        """
        wanted = None if trucks is None else sorted(map(str, trucks))
        read = None if columns is None else list(dict.fromkeys([*columns, *([] if wanted is None else ["truck_id"])]))
        tables = []
        for path, metadata, groups in zip(self.paths, self._metadata, self.row_groups(trucks)):
            if not groups:
                continue
            with refuse_corrupt(path):
                table = _chunk_file(path, metadata).read_row_groups(groups, columns=read)
            if wanted is not None:
                table = table.filter(pc.is_in(table["truck_id"], value_set=pa.array(wanted, pa.string())))
            tables.append(table)
        if not tables:  # no chunk holds the trucks: an empty table of the columns asked for
            schema = self._metadata[0].schema.to_arrow_schema()
            tables = [schema.empty_table().select(read) if read is not None else schema.empty_table()]
        table = pa.concat_tables(tables, promote_options="permissive")
        return table if columns is None else table.select(list(dict.fromkeys(columns)))

    def read(self, columns: list[str] | None = None, trucks: list[str] | None = None) -> pd.DataFrame:
        """:func:`read_steps` from this index (the parameters and the row order are documented there)."""
        if not self.paths:
            return pd.DataFrame(columns=columns or [])
        read = columns
        if columns is not None and "truck_id" in columns and TRIP_COLUMN not in columns:
            read = [*columns, TRIP_COLUMN] if TRIP_COLUMN in self.columns else columns
        steps = self.read_table(read, trucks).to_pandas()
        if TRIP_COLUMN in steps.columns and "truck_id" in steps.columns:
            steps["truck_id"] = trip_ids(steps["truck_id"], steps[TRIP_COLUMN].to_numpy())
        return steps if read is columns else steps.drop(columns=TRIP_COLUMN)

    def row_counts(self) -> pd.Series:
        """Recorded rows per truck, indexed by truck id in sorted order (reads only ``truck_id``)."""
        counts: dict[str, int] = {}
        for path, metadata in zip(self.paths, self._metadata):
            with refuse_corrupt(path):
                ids = _chunk_file(path, metadata).read(columns=["truck_id"])["truck_id"]
            found = pc.value_counts(ids)
            values = found.field("values")
            names = (values.dictionary.take(values.indices) if pa.types.is_dictionary(values.type)
                     else values).to_pylist()
            for name, count in zip(names, found.field("counts").to_pylist()):
                counts[name] = counts.get(name, 0) + count
        return pd.Series(counts, dtype=np.int64, name="rows").rename_axis("truck_id").sort_index()

    def groups(self, max_rows: int | None = None) -> list[list[str]]:
        """The run's trucks in id order, in groups of at most ``max_rows`` rows (default
        :data:`MAX_ROWS_PER_GROUP`): :func:`partition_trucks` of :meth:`row_counts`; empty without steps."""
        return partition_trucks(self.row_counts(), MAX_ROWS_PER_GROUP if max_rows is None else max_rows)


def read_steps(run_dir: Path, columns: list[str] | None = None, trucks: list[str] | None = None) -> pd.DataFrame:
    """The recorded truck-steps (optionally only some columns, only some trucks) as one DataFrame.

    Rows come in the order of the files: chunk by chunk, in a chunk by truck
    and each truck's rows in time order (module docstring), so the steps of
    a subset of trucks are exactly those rows of the whole table.
    ``truck_id`` and ``edge`` come back as pandas categoricals.  In a run
    whose trucks drive several trips, ``truck_id`` names the trip, the unit
    every analysis scores: the truck id for a truck's first trip,
    ``<truck_id>.trip<k>`` for its later ones (the trip's ``vehicle_id`` in
    :func:`analysis.rundir.read_trucks`).  Reading several sets of trucks of
    one run: :class:`StepChunks` parses the chunks' footers once.

    Parameters
    ----------
    run_dir : path
    columns : list of str, optional
        Step columns (default: all).
    trucks : list of str, optional
        Truck ids whose rows to read (default: every truck), e.g. one of
        :func:`truck_groups`; only the row groups that hold them are read.
    """
    return StepChunks(run_dir).read(columns, trucks)


def truck_row_counts(run_dir: Path) -> pd.Series:
    """Recorded rows per truck, indexed by truck id in sorted order (:meth:`StepChunks.row_counts`)."""
    return StepChunks(run_dir).row_counts()


def truck_groups(run_dir: Path, max_rows: int | None = None) -> list[list[str]]:
    """The run's trucks in groups of at most ``max_rows`` recorded rows (:meth:`StepChunks.groups`)."""
    return StepChunks(run_dir).groups(max_rows)


def step_columns(run_dir: Path) -> list[str]:
    """Names of the recorded step columns (from the first chunk's schema)."""
    paths = chunk_paths(run_dir)
    if not paths:
        return []
    with refuse_corrupt(paths[0]):
        return pq.read_schema(paths[0]).names
