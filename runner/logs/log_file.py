"""A log file as a table: CSV or parquet by suffix, with one clear line for every file the bench cannot read.

A CSV log is UTF-8 text, comma-separated, with one header line.  Refused,
each with a :class:`runner.logs.frames.LogError` naming the file: a path
that is not a file, an unknown suffix, binary content in a CSV (the offset
and value of the first byte that cannot be in UTF-8 text — a NUL or an
invalid UTF-8 sequence — with a hint when the file is parquet), an empty
CSV, a repeated column name, a malformed CSV (pandas' tokenizer message), a
header of one column holding another separator (``;``, tab, ``|``), and a
``.parquet`` file pyarrow cannot read.
"""

from __future__ import annotations

import codecs
import csv
from pathlib import Path

import pandas as pd
import pyarrow as pa

from runner.logs.frames import LogError

#: The first bytes of a parquet file.
PARQUET_MAGIC = b"PAR1"
#: Separators a one-column header that holds them was meant to be split on.
OTHER_SEPARATORS = ";\t|"


def _binary_offset(path: Path, chunk_bytes: int = 1 << 20) -> tuple[int, int] | None:
    """(offset, byte) of the first byte that cannot be in a UTF-8 text file — a NUL, or a byte that is not valid
    UTF-8 — or None when the whole file is UTF-8 text."""
    decoder = codecs.getincrementaldecoder("utf-8")()
    offset = 0
    with path.open("rb") as file:
        while chunk := file.read(chunk_bytes):
            found = [(offset + nul, 0)] if (nul := chunk.find(b"\0")) >= 0 else []
            pending = len(decoder.getstate()[0])  # bytes of a character split across the chunks
            try:
                decoder.decode(chunk)
            except UnicodeDecodeError as err:  # err.object: the pending bytes, then the chunk
                found.append((offset - pending + err.start, err.object[err.start]))
            if found:
                return min(found)
            offset += len(chunk)
    try:
        decoder.decode(b"", final=True)
    except UnicodeDecodeError as err:
        return offset - len(err.object) + err.start, err.object[err.start]
    return None


def _read_csv(path: Path) -> pd.DataFrame:
    """A CSV log as a DataFrame (:func:`read_table`)."""
    binary = _binary_offset(path)
    if binary is not None:
        with path.open("rb") as file:
            looks_parquet = file.read(4) == PARQUET_MAGIC
        hint = "; it is a parquet file: name it .parquet" if looks_parquet else "; a CSV log is UTF-8 text"
        raise LogError(f"{path}: not a CSV or parquet log (binary content at byte {binary[0]}: "
                       f"0x{binary[1]:02x}{hint})")
    with path.open(newline="", encoding="utf-8") as file:
        header = next(csv.reader(file), [])
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise LogError(f"{path}: column(s) {', '.join(map(repr, repeated))} appear more than once in the header")
    try:
        table = pd.read_csv(path)
    except pd.errors.EmptyDataError:
        raise LogError(f"{path}: empty log (no header, no rows)") from None
    except pd.errors.ParserError as err:
        raise LogError(f"{path}: not a well-formed CSV ({str(err).strip()})") from None
    if len(table.columns) == 1 and (separator := next((c for c in OTHER_SEPARATORS if c in table.columns[0]), None)):
        raise LogError(f"{path}: the header is one column {table.columns[0][:60]!r}: the log is separated by "
                       f"{separator!r}, not by commas; save it as comma-separated CSV")
    return table


def read_table(path: str | Path) -> pd.DataFrame:
    """A CSV or parquet file as a DataFrame (by suffix).

    Raises
    ------
    FileNotFoundError
        No such file.
    LogError
        Not a file, an unknown suffix, binary content in a CSV, an empty or
        malformed CSV, or a parquet file pyarrow cannot read (one line naming
        the file).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"file not found: {path}")
    if not path.is_file():
        raise LogError(f"{path}: not a file (give a .csv or .parquet log)")
    if path.suffix == ".parquet":
        try:
            return pd.read_parquet(path)
        except (pa.ArrowException, OSError) as err:
            raise LogError(f"{path}: not a parquet log ({str(err).splitlines()[0]})") from None
    if path.suffix == ".csv":
        return _read_csv(path)
    raise LogError(f"{path}: unknown file type {path.suffix!r} (use .csv or .parquet)")
