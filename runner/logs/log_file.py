"""A log file as a table: CSV or parquet by suffix, with one clear line for every file the bench cannot read.

A CSV log is UTF-8 text, comma-separated, with one header line.  Refused,
each with a :class:`runner.logs.frames.LogError` naming the file: a path
that is not a file, an unknown suffix, binary content in a CSV (the offset
and value of the first byte that cannot be in UTF-8 text — a NUL or an
invalid UTF-8 sequence — with a hint when the file is parquet), an empty
CSV, a repeated column name, a malformed CSV (pandas' tokenizer message), a
header of one column holding another separator (``;``, tab, ``|``), a
``.parquet`` file pyarrow cannot read, and a damaged parquet file whose
pandas metadata (the JSON text under the schema metadata key ``b"pandas"``
that tells pandas how to rebuild the DataFrame) is not UTF-8, not a JSON
object, or does not describe the file's columns.  Such a file is refused,
not read without that metadata: the footer holding it has no checksum, so
bytes that changed there say the file was damaged after it was written, and
its data pages may be too.
"""

from __future__ import annotations

import codecs
import csv
import json
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from runner.logs.frames import LogError

#: The first bytes of a parquet file.
PARQUET_MAGIC = b"PAR1"
#: Separators a one-column header that holds them was meant to be split on.
OTHER_SEPARATORS = ";\t|"
#: The schema metadata key of the JSON text pandas rebuilds its DataFrame from.
PANDAS_METADATA_KEY = b"pandas"
#: What pandas raises when the pandas metadata (valid JSON) does not describe the file's columns.
_METADATA_MISMATCH = (LookupError, TypeError, ValueError, AttributeError, SyntaxError)
#: The start of the message on a parquet file whose pandas metadata is damaged.
_DAMAGED = "{path}: a damaged parquet log: its pandas metadata (schema metadata key 'pandas')"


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


def _check_pandas_metadata(path: Path, text: bytes) -> None:
    """LogError naming ``path`` unless the pandas metadata ``text`` is a JSON object in UTF-8."""
    damaged = _DAMAGED.format(path=path)
    try:
        document = json.loads(text.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise LogError(f"{damaged} is not UTF-8 text (byte {err.start}: 0x{text[err.start]:02x})") from None
    except json.JSONDecodeError as err:
        raise LogError(f"{damaged} is not JSON ({err.msg} at character {err.pos})") from None
    if not isinstance(document, dict):
        raise LogError(f"{damaged} is not a JSON object ({str(document)[:60]!r})")


def _read_parquet(path: Path) -> pd.DataFrame:
    """A parquet log as a DataFrame (:func:`read_table`)."""
    try:
        metadata = pq.read_schema(path).metadata or {}
    except (pa.ArrowException, OSError) as err:
        raise LogError(f"{path}: not a parquet log ({str(err).splitlines()[0]})") from None
    if PANDAS_METADATA_KEY in metadata:
        _check_pandas_metadata(path, metadata[PANDAS_METADATA_KEY])
    try:
        return pd.read_parquet(path)
    except (pa.ArrowException, OSError) as err:
        raise LogError(f"{path}: not a parquet log ({str(err).splitlines()[0]})") from None
    except _METADATA_MISMATCH as err:
        reason = f"{type(err).__name__}: {(str(err).splitlines() or [''])[0]}"
        if PANDAS_METADATA_KEY not in metadata:
            raise LogError(f"{path}: a parquet file pandas cannot read as a table ({reason})") from None
        raise LogError(f"{_DAMAGED.format(path=path)} does not describe its columns ({reason})") from None


def read_table(path: str | Path) -> pd.DataFrame:
    """A CSV or parquet file as a DataFrame (by suffix).

    Raises
    ------
    FileNotFoundError
        No such file.
    LogError
        Not a file, an unknown suffix, binary content in a CSV, an empty or
        malformed CSV, a parquet file pyarrow cannot read, or one whose pandas
        metadata is damaged (one line naming the file).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"file not found: {path}")
    if not path.is_file():
        raise LogError(f"{path}: not a file (give a .csv or .parquet log)")
    if path.suffix == ".parquet":
        return _read_parquet(path)
    if path.suffix == ".csv":
        return _read_csv(path)
    raise LogError(f"{path}: unknown file type {path.suffix!r} (use .csv or .parquet)")
