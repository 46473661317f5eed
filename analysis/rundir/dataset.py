"""A batch directory's parquet dataset: every run's summary or steps as one table, written and read.

:func:`link_dataset` (called by ``massgrade batch``) links each complete run's files
into ``DIR/dataset/summary/run=<run>/part-0.parquet`` and
``DIR/dataset/steps/run=<run>/part-<k>.parquet``, a hive-partitioned dataset
that ``pyarrow.dataset.dataset(path, partitioning="hive")`` (or Dask, Spark,
DuckDB) reads as it is.  Here the partition key comes back as a ``run``
column of strings; runs with different estimator variants have different
step columns, and the dataset's schema is their union (missing columns are
null).  ``DIR/batch.json`` lists the runs with their grid points.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds

from analysis.rundir.layout import (
    BATCH_FILE, DATASET_DIR, DATASET_TABLES, RUN_COLUMN, SUMMARY_FILE, dataset_part_name, dataset_partition,
)
from analysis.rundir.records import read_batch_record, refuse_corrupt
from analysis.rundir.runs import load_summary
from analysis.rundir.steps import chunk_paths

_PARTITIONING = ds.partitioning(pa.schema([(RUN_COLUMN, pa.string())]), flavor="hive")
#: Parquet whose page checksums are verified on read (the step chunks carry them).
_VERIFIED_PARQUET = ds.ParquetFileFormat(
    default_fragment_scan_options=ds.ParquetFragmentScanOptions(page_checksum_verification=True))


def batch_dataset(batch_dir: str | Path, table: str) -> ds.Dataset:
    """The ``summary`` or ``steps`` dataset of a batch directory, schema unified over runs.

    Raises
    ------
    FileNotFoundError
        ``batch_dir`` holds no ``dataset/<table>`` (is it a batch directory?).
    ValueError
        ``table`` is neither ``"summary"`` nor ``"steps"``.
    """
    if table not in DATASET_TABLES:
        raise ValueError(f"table = {table!r}: a batch dataset holds 'summary' and 'steps'")
    path = Path(batch_dir) / DATASET_DIR / table
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: not found (is {batch_dir} a massgrade batch directory?)")
    found = ds.dataset(path, format=_VERIFIED_PARQUET, partitioning=_PARTITIONING)
    schemas = [fragment.physical_schema for fragment in found.get_fragments()]
    if not schemas:
        return found
    schema = pa.unify_schemas([*schemas, pa.schema([(RUN_COLUMN, pa.string())])], promote_options="permissive")
    return ds.dataset(path, format=_VERIFIED_PARQUET, partitioning=_PARTITIONING, schema=schema)


def batch_runs(batch_dir: str | Path) -> pd.DataFrame:
    """One row per run of the batch (``batch.json``): run, run_id, config_hash, source, status, grid_point."""
    return pd.DataFrame(read_batch_record(batch_dir)["runs"])


def complete_run_dirs(batch_dir: str | Path) -> list[Path]:
    """The run directories of the batch's complete runs, in batch order."""
    runs = batch_runs(batch_dir)
    return [Path(batch_dir) / name for name in runs.loc[runs["status"] == "complete", RUN_COLUMN]]


def is_batch_dir(path: str | Path) -> bool:
    """The directory is a batch directory (it holds ``batch.json``), not a run directory."""
    return (Path(path) / BATCH_FILE).is_file()


def expand_run_dirs(paths: list[str | Path]) -> list[Path]:
    """Run directories for commands that take RUN_DIR ...: a batch directory stands for its complete runs."""
    return [run for path in paths for run in (complete_run_dirs(path) if is_batch_dir(path) else [Path(path)])]


def read_batch_summary(batch_dir: str | Path) -> pd.DataFrame:
    """Every complete run's summary, one row per (run, truck, estimator, quantity), ``run`` column first."""
    return _read(batch_dataset(batch_dir, "summary"), None, None, batch_dir)


def read_batch_steps(batch_dir: str | Path, columns: list[str] | None = None,
                     runs: list[str] | None = None) -> pd.DataFrame:
    """Recorded truck-steps of the batch's runs (all, or ``runs``), optionally only ``columns``.

    Raises
    ------
    ValueError
        A run or a column that the dataset does not hold (the message lists
        what it holds).
    """
    return _read(batch_dataset(batch_dir, "steps"), columns, runs, batch_dir)


def _read(dataset: ds.Dataset, columns: list[str] | None, runs: list[str] | None, batch_dir) -> pd.DataFrame:
    names = dataset.schema.names
    if columns is not None:
        unknown = [c for c in columns if c not in names]
        if unknown:
            raise ValueError(
                f"{batch_dir}: no column {unknown[0]!r} in the batch dataset (columns: {', '.join(names)})")
        columns = [RUN_COLUMN, *(c for c in columns if c != RUN_COLUMN)]
    else:
        columns = [RUN_COLUMN, *(c for c in names if c != RUN_COLUMN)]
    row_filter = None
    if runs is not None:
        held = sorted(batch_runs(batch_dir).query("status == 'complete'")[RUN_COLUMN])
        unknown = [r for r in runs if r not in held]
        if unknown:
            raise ValueError(f"{batch_dir}: no complete run {unknown[0]!r} in the batch (runs: {', '.join(held)})")
        row_filter = ds.field(RUN_COLUMN).isin(runs)
    with refuse_corrupt(Path(batch_dir) / DATASET_DIR):
        table = dataset.to_table(columns=columns, filter=row_filter)
    return table.to_pandas()


def pool_summaries(runs: dict[str, Path]) -> pd.DataFrame:
    """The runs' ``summary.parquet`` one after the other, a :data:`RUN_COLUMN` column (the run's name) first.

    Parameters
    ----------
    runs : dict of str to Path
        Run name (its directory name in the batch) -> run directory, in batch order.
    """
    frames = [load_summary(run_dir).assign(**{RUN_COLUMN: name}) for name, run_dir in runs.items()]
    if not frames:
        return pd.DataFrame({RUN_COLUMN: pd.Series(dtype=str)})
    pooled = pd.concat(frames, ignore_index=True)
    return pooled[[RUN_COLUMN, *(c for c in pooled.columns if c != RUN_COLUMN)]]


def link_dataset(batch_dir: str | Path, runs: dict[str, Path]) -> Path:
    """Make ``batch_dir/dataset/{summary,steps}/run=<name>/`` for ``runs`` (name -> run directory), and only them.

    The files are hard links to the runs' own files (a copy where the batch
    directory spans file systems).  Each partition is filled in a hidden
    temporary directory (which dataset readers skip) and then renamed into
    place, so a reader sees a run's whole partition or none of it.
    Partitions of other runs are removed.

    Returns
    -------
    Path
        ``batch_dir/dataset``.
    """
    files = {
        "summary": {name: [Path(run_dir) / SUMMARY_FILE] for name, run_dir in runs.items()},
        "steps": {name: chunk_paths(run_dir) for name, run_dir in runs.items()},
    }
    for table, parts in files.items():
        wanted = {dataset_partition(batch_dir, table, name) for name in parts}
        table_dir = Path(batch_dir) / DATASET_DIR / table
        table_dir.mkdir(parents=True, exist_ok=True)
        for stale in table_dir.iterdir():
            if stale in wanted:
                continue
            if stale.is_dir():
                shutil.rmtree(stale)
            else:
                stale.unlink()
        for name, sources in parts.items():
            _replace_partition(dataset_partition(batch_dir, table, name), sources)
    return Path(batch_dir) / DATASET_DIR


def _replace_partition(partition: Path, sources: list[Path]) -> None:
    staging = partition.with_name(f".{partition.name}.tmp-{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    for k, source in enumerate(sources):
        _link_or_copy(source, staging / dataset_part_name(k))
    retired = partition.with_name(f".{partition.name}.old-{os.getpid()}")
    if partition.exists():
        os.replace(partition, retired)
    os.replace(staging, partition)
    shutil.rmtree(retired, ignore_errors=True)


def _link_or_copy(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError:  # another file system (or no hard links there): copy
        shutil.copyfile(source, target)
