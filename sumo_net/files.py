"""Atomic file writes: write a temporary file beside the target, then rename; and the one TOML reader.

A reader (or a run killed mid-write) sees the old file or the new one, never
half of one.  The one implementation for the whole project: sumo_net,
runner and analysis write every file through :func:`write_atomically`.

Every TOML file a user gives (experiment, network spec, vehicle file,
estimators file) is read with :func:`read_toml`, which refuses a file that is
not UTF-8 text or not valid TOML with one line naming it.
"""

from __future__ import annotations

import errno
import json
import os
import tomllib
from pathlib import Path
from collections.abc import Callable, Sequence
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq


def read_toml(path: Path) -> dict:
    """The parsed TOML document of the file ``path`` (which must exist).

    Raises
    ------
    ValueError
        The file is not UTF-8 text (the message gives the offset and value of
        the first bad byte) or not valid TOML (tomllib's line and column);
        one line naming the file.
    """
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{path}: not a TOML file (byte {err.start} is 0x{data[err.start]:02x}, "
                         "not UTF-8 text)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML ({err})") from None


def write_atomically(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name, ``.<name>.tmp-<pid>``, is unique per process, hidden
    and matches no ``*.parquet`` / ``*.png`` glob (so writers that pick a format
    by suffix must be told it, e.g. ``savefig(tmp, format="png")``); it is
    removed if ``write`` fails.  The rename is atomic on POSIX file systems.

    Raises
    ------
    OSError
        The folder or the file cannot be written (disk full, read-only,
        no permission): of the errno's class, naming ``path`` as its filename;
        the file ``path`` is then as it was before.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        os.replace(tmp, path)
    except OSError as err:  # pyarrow's carry no errno: EIO
        raise OSError(err.errno or errno.EIO, err.strerror or str(err), str(path)) from err
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_figure_png(fig, path: Path, dpi: int = 100) -> Path:
    """Save a matplotlib figure to ``path`` as PNG atomically, then close it (also when saving fails)."""
    import matplotlib.pyplot as plt

    try:
        return write_atomically(Path(path), lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    finally:
        plt.close(fig)


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_csv_atomic(frame: pd.DataFrame, path: Path, float_format: str = "%.10g") -> Path:
    """Write a table as CSV (no index, fixed float format, so equal data give equal bytes)."""
    return write_text_atomic(path, frame.to_csv(index=False, float_format=float_format, lineterminator="\n"))


def write_parquet(path: Path, table: pa.Table, row_group_sizes: Sequence[int] | None = None, **options: Any) -> Path:
    """Write an Arrow table to parquet atomically (``options``: keywords of ``pyarrow.parquet.write_table``); with
    ``row_group_sizes`` (rows, summing to the table's) one row group of each length, in order."""
    if row_group_sizes is None:
        return write_atomically(path, lambda tmp: pq.write_table(table, tmp, **options))

    def write(tmp: Path) -> None:
        with pq.ParquetWriter(tmp, table.schema, **options) as writer:
            offset = 0
            for size in row_group_sizes:
                writer.write_table(table.slice(offset, size), row_group_size=size)
                offset += size
    return write_atomically(path, write)


def write_json(path: Path, data: Any) -> Path:
    """Write JSON (sorted keys, indented) atomically."""
    return write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")
