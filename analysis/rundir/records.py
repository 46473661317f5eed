"""The JSON records of run and batch directories, and the schema version they carry.

``experiment.json``, ``run.json``, ``manifest.json`` and ``batch.json`` are
written here with ``"schema_version":`` :data:`SCHEMA_VERSION` and read here:

* version 1 — every directory written before the version was recorded (no
  ``schema_version`` key).  Its layout is that of version 2, so it is read as
  it is (migrated on read: the record comes back with the current version);
* version 2 — this code's;
* any other version is refused with one line naming the file, its version and
  the versions this code reads (:class:`SchemaVersionError`).

``summary.parquet`` carries no version: equal experiments give equal bytes.

A file of a run or batch directory that is truncated or corrupted (not
JSON, not UTF-8, not a readable parquet file) is refused by every reader
with one line naming it (:class:`CorruptFileError`, :func:`refuse_corrupt`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pyarrow as pa

from analysis.rundir.layout import (
    BATCH_FILE, EXPERIMENT_FILE, MANIFEST_FILE, RUN_COLUMN, RUN_FILE, SUMMARY_FILE,
)
from sumo_net.files import write_json

#: The run-directory schema this code writes.
SCHEMA_VERSION = 2
#: The schemas this code reads (older ones are migrated on read).
READ_VERSIONS = (1, 2)
#: The key of the version in every record.
VERSION_KEY = "schema_version"


class SchemaVersionError(ValueError):
    """A file of a run directory (or a checkpoint) has a version this code does not read."""


class CorruptFileError(ValueError):
    """A file of a run or batch directory that cannot be read: truncated or corrupted."""


@contextmanager
def refuse_corrupt(path: Path) -> Iterator[None]:
    """Turn a failure to decode ``path`` (JSON, UTF-8, parquet/Arrow, I/O) into a one-line CorruptFileError.

    A missing file (FileNotFoundError) and a version refusal pass unchanged.
    """
    try:
        yield
    except (FileNotFoundError, SchemaVersionError, CorruptFileError):
        raise
    except (OSError, ValueError, pa.ArrowException) as err:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        detail = (str(err).strip().splitlines() or [type(err).__name__])[0]
        raise CorruptFileError(f"{path}: truncated or corrupted ({detail}); run the experiment again "
                               "(a stopped run: massgrade run --resume)") from None


def version_error(path: Path, what: str, found: object, readable: tuple[int, ...],
                  hint: str = "") -> SchemaVersionError:
    """The one-line refusal: ``PATH: <what> version N; this massgrade reads versions 1-2[ (hint)]``."""
    versions = f"version {readable[0]}" if len(readable) == 1 else f"versions {readable[0]}-{readable[-1]}"
    return SchemaVersionError(f"{path}: {what} version {found}; this massgrade reads {versions}"
                              + (f" ({hint})" if hint else ""))


def record_version(record: dict) -> int:
    """The schema version of a record as read (1 when it has none)."""
    return record.get(VERSION_KEY, 1)


def read_json(run_dir: str | Path, name: str) -> dict:
    """One of the directory's JSON records, checked and migrated to :data:`SCHEMA_VERSION`.

    A batch directory (it holds ``batch.json``) gets a message that lists its
    runs: commands on one run take one of them, ``massgrade compare`` takes the
    batch as a whole.

    Raises
    ------
    FileNotFoundError
        No such file (the message names it).
    SchemaVersionError
        The record's ``schema_version`` is not one of :data:`READ_VERSIONS`.
    """
    path = Path(run_dir) / name
    if not path.is_file():
        batch = Path(run_dir) / BATCH_FILE
        if name != BATCH_FILE and batch.is_file():
            runs = [run[RUN_COLUMN] for run in read_json(run_dir, BATCH_FILE)["runs"]]
            raise FileNotFoundError(
                f"{run_dir} is a batch directory, not a run directory: give one of its runs "
                f"({', '.join(runs)}), or compare them all with: massgrade compare {run_dir}")
        raise FileNotFoundError(f"{path}: not found (is {run_dir} a massgrade run directory?)")
    with refuse_corrupt(path):
        record = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(record, dict):
        raise CorruptFileError(f"{path}: truncated or corrupted (not a JSON object)")
    version = record_version(record)
    if version not in READ_VERSIONS:
        kind = "batch-directory" if name == BATCH_FILE else "run-directory"
        raise version_error(path, f"{kind} schema", version, READ_VERSIONS)
    return {**record, VERSION_KEY: SCHEMA_VERSION}


def _write(directory: str | Path, name: str, record: dict, schema_version: int) -> Path:
    """Write a record with its version (version 1, which predates the key, without it)."""
    record = {key: value for key, value in record.items() if key != VERSION_KEY}
    versioned = record if schema_version == 1 else {**record, VERSION_KEY: schema_version}
    return write_json(Path(directory) / name, versioned)


def read_experiment(run_dir: str | Path) -> dict:
    """``experiment.json``: the experiment's record (run id, config hash, seed, resolved settings)."""
    return read_json(run_dir, EXPERIMENT_FILE)


def write_experiment(run_dir: str | Path, record: dict, schema_version: int = SCHEMA_VERSION) -> Path:
    """Write ``experiment.json`` (atomically, with the schema version: this code's unless told another)."""
    return _write(run_dir, EXPERIMENT_FILE, record, schema_version)


def read_run_record(run_dir: str | Path) -> dict:
    """``run.json``: how the run ended (status, steps, wall time, SUMO trouble), or why it failed."""
    return read_json(run_dir, RUN_FILE)


def write_run_record(run_dir: str | Path, record: dict, schema_version: int = SCHEMA_VERSION) -> Path:
    """Write ``run.json`` (atomically, with the schema version); ``record`` holds at least ``status``."""
    return _write(run_dir, RUN_FILE, record, schema_version)


def read_manifest(run_dir: str | Path) -> dict:
    """``manifest.json``: status, chunks written, rows, last simulated time, step and decimation."""
    return read_json(run_dir, MANIFEST_FILE)


def write_manifest(run_dir: str | Path, status: str, chunks: list[str], rows: int, last_t_s: float | None,
                   record_every: int, step_s: float, schema_version: int = SCHEMA_VERSION) -> Path:
    """Write ``manifest.json`` (atomically): what the recorder has on disk.

    Parameters
    ----------
    status : str
        ``running``, ``complete``, ``interrupted`` or ``failed``.
    chunks : list of str
        The step chunks on disk, in order (only these are part of the run).
    rows : int
        Rows in those chunks.
    last_t_s : float or None
        Simulated time of the last recorded step, s (None before the first).
    record_every : int
        One step in ``record_every`` is recorded.
    step_s : float
        Simulation step, s.
    schema_version : int
        The version recorded (default this code's).
    """
    return _write(run_dir, MANIFEST_FILE, {
        "status": status, "chunks": list(chunks), "rows": rows, "last_t_s": last_t_s,
        "record_every": record_every, "step_s": step_s, "updated_unix_s": round(time.time(), 3)}, schema_version)


def read_batch_record(batch_dir: str | Path) -> dict:
    """``batch.json``: ``runs``, one record per run (run, run_id, config_hash, source, grid_point, status)."""
    return read_json(batch_dir, BATCH_FILE)


def write_batch_record(batch_dir: str | Path, runs: list[dict], schema_version: int = SCHEMA_VERSION) -> Path:
    """Write ``batch.json`` (atomically) listing ``runs``; each holds its :data:`RUN_COLUMN` and ``status``."""
    return _write(batch_dir, BATCH_FILE, {"runs": runs}, schema_version)


def is_run_dir(path: str | Path) -> bool:
    """The directory holds a run's record (``experiment.json``, ``manifest.json`` or ``run.json``)."""
    return any((Path(path) / name).exists() for name in (EXPERIMENT_FILE, MANIFEST_FILE, RUN_FILE))


def remove_results(run_dir: str | Path) -> None:
    """Delete ``run.json`` and ``summary.parquet``: a (re)started run's results exist only once it ends."""
    for name in (RUN_FILE, SUMMARY_FILE):
        (Path(run_dir) / name).unlink(missing_ok=True)


def completed_hash(run_dir: str | Path) -> str | None:
    """The config hash of a complete run in ``run_dir`` ("" if it records none), None if not complete.

    Complete: ``run.json`` says ``"status": "complete"`` and ``summary.parquet`` exists.
    """
    run_dir = Path(run_dir)
    if not ((run_dir / RUN_FILE).is_file() and (run_dir / SUMMARY_FILE).is_file()):
        return None
    record = read_run_record(run_dir)
    return record.get("config_hash", "") if record.get("status") == "complete" else None
