"""runner.logs.vehicle_log on the inputs a user gets wrong: each is one line naming the file (and the column, row
and value where there is one), exit code 2 through the CLI, and nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from runner.cli.main import EXIT_BAD_INPUT, main
from runner.logs.frames import LogError
from runner.logs.vehicle_file import read_vehicle_file
from runner.logs.log_file import _binary_offset, read_table
from runner.logs.vehicle_log import read_vehicle_log

N_ROWS = 50


def _log() -> pd.DataFrame:
    """A valid log: 10 Hz, 5 s, traction force at the wheels, a mass reference."""
    times = np.round(np.arange(N_ROWS) * 0.1, 6)
    return pd.DataFrame({"time_s": times, "speed_mps": 10.0 + 0.2 * times, "accel_mps2": 0.2,
                         "traction_force_n": 4000.0, "brake": 0, "mass_ref_kg": 9000.0})


@pytest.fixture
def vehicle(tmp_path):
    path = tmp_path / "vehicle.toml"
    path.write_text("")
    return path


def _refused(path: Path, vehicle: Path, capsys) -> str:
    """The one line ``massgrade estimate`` prints for ``path`` (checking the exit code and that nothing was written)."""
    out = path.parent / "out"
    assert main(["estimate", str(path), "--vehicle", str(vehicle), "--out", str(out)]) == EXIT_BAD_INPUT
    assert not out.exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"massgrade: error: {path}: "), err
    return err


def test_a_valid_log_reads(vehicle, tmp_path):
    path = tmp_path / "log.csv"
    _log().to_csv(path, index=False)
    log = read_vehicle_log(path, read_vehicle_file(vehicle))
    assert len(log.time_s) == N_ROWS and log.traction_given and log.mass_ref_kg[0] == 9000.0


@pytest.mark.parametrize("content, message", [
    (b"\x89PNG\r\n\x1a\n" + bytes(range(256)), r"not a CSV or parquet log \(binary content at byte 0: 0x89; "),
    (b"time_s,speed_mps\n0.0,1.0\n0.1,\x001.0\n", r"binary content at byte 29: 0x00; a CSV log is UTF-8 text\)"),
    (b"time_s,speed_mps,note\n0.0,1.0,\xe9t\xe9\n", r"binary content at byte 30: 0xe9; a CSV log is UTF-8 text"),
])
def test_a_binary_file_given_as_a_csv_log_names_the_first_binary_byte(content, message, vehicle, tmp_path, capsys):
    path = tmp_path / "log.csv"
    path.write_bytes(content)
    assert content[int(message.split("byte ")[1].split(":")[0])] == int(message.split("0x")[1][:2], 16)
    assert pytest.raises(LogError, read_table, path).match(message)
    _refused(path, vehicle, capsys)


def test_the_binary_offset_is_exact_across_read_chunks(tmp_path):
    path = tmp_path / "log.csv"
    text = "time_s,note\n" + "".join(f"{k},Überhöhung °\n" for k in range(40))  # valid UTF-8, 2-byte characters
    path.write_text(text, encoding="utf-8")
    for chunk_bytes in (1, 2, 3, 7, 1 << 20):  # characters split across chunks are still valid
        assert _binary_offset(path, chunk_bytes) is None
    data = text.encode() + b"41,\xff\n"
    path.write_bytes(data)
    for chunk_bytes in (1, 2, 3, 7, 1 << 20):
        assert _binary_offset(path, chunk_bytes) == (len(data) - 2, 0xFF)
    path.write_bytes(data[:-2] + "é".encode()[:1])  # the file ends inside a character
    assert _binary_offset(path, 5) == (len(data) - 2, 0xC3)


def test_a_parquet_file_named_csv_and_a_csv_named_parquet(vehicle, tmp_path, capsys):
    parquet_as_csv = tmp_path / "log.csv"
    _log().to_parquet(parquet_as_csv)
    assert "it is a parquet file: name it .parquet)" in _refused(parquet_as_csv, vehicle, capsys)
    csv_as_parquet = tmp_path / "p" / "log.parquet"
    csv_as_parquet.parent.mkdir()
    _log().to_csv(csv_as_parquet, index=False)
    assert "log.parquet: not a parquet log (" in _refused(csv_as_parquet, vehicle, capsys)


@pytest.mark.parametrize("text, message", [
    ("", r"empty log \(no header, no rows\)$"),
    ("\n\n", r"empty log \(no header, no rows\)$"),
    ("time_s,speed_mps,traction_force_n\n",
     r"the log has no rows, only the header \(time_s, speed_mps, traction_force_n\)"),
    ("time_s,speed_mps\n0.0,1.0\n0.1,1.0,7\n", r"not a well-formed CSV \(Error tokenizing data.*line 3, saw 3\)"),
    ("time_s;speed_mps;traction_force_n\n0,1,2\n", r"the header is one column 'time_s;speed_mps;traction_force_n': the "
                                                   r"log is separated by ';', not by commas"),
    ("time_s,speed_mps,speed_mps,traction_force_n\n0,1,1,2\n0.1,1,1,2\n",
     r"column\(s\) 'speed_mps' appear more than once in the header"),
    ("time [s],speed [m/s]\n0,1\n0.1,1\n", r"missing column\(s\) \['time_s', 'speed_mps'\] \(.*\); the log has: "
                                           r"time \[s\], speed \[m/s\]"),
])
def test_empty_header_only_malformed_and_mislabelled_csvs(text, message, vehicle, tmp_path, capsys):
    path = tmp_path / "log.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=r"log\.csv: " + message):
        read_vehicle_log(path, read_vehicle_file(vehicle))
    _refused(path, vehicle, capsys)


@pytest.mark.parametrize("column, value", [("speed_mps", np.inf), ("accel_mps2", -np.inf), ("mass_ref_kg", np.inf)])
def test_inf_in_a_log_column_names_column_row_and_time(column, value, vehicle, tmp_path, capsys):
    log = _log()
    log.loc[17, column] = value
    path = tmp_path / "log.csv"
    log.to_csv(path, index=False)
    assert "inf" in path.read_text().splitlines()[18]  # as a user's file has it
    expected = (f"log.csv: column '{column}' has {value:g} at row 17 (time_s = 1.7); an infinite value is not a "
                "measurement")
    with pytest.raises(LogError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        read_vehicle_log(path, read_vehicle_file(vehicle))
    assert expected in _refused(path, vehicle, capsys)


@pytest.mark.parametrize("column, values, message", [
    ("time_s", pd.date_range("2024-05-01 08:00", periods=N_ROWS, freq="100ms"), r"'time_s' holds datetime64\[.*\] "
                                                                                 r"values: give numbers"),
    ("time_s", pd.to_timedelta(np.arange(N_ROWS) * 0.1, unit="s"), r"'time_s' holds timedelta64\[.*\] values"),
    ("speed_mps", np.r_[True, np.zeros(N_ROWS - 1, dtype=bool)], r"'speed_mps' holds bool values: give numbers"),
    ("speed_mps", ["fast"] + ["10.0"] * (N_ROWS - 1), r"'speed_mps' row 0: 'fast' is not a number"),
    ("brake", ["yes"] * N_ROWS, r"'brake' row 0: 'yes' is not 0/1"),
])
def test_a_parquet_log_with_a_column_of_the_wrong_type(column, values, message, vehicle, tmp_path, capsys):
    path = tmp_path / "log.parquet"
    pq.write_table(pa.Table.from_pandas(_log().assign(**{column: values}), preserve_index=False), path)
    with pytest.raises(LogError, match=r"log\.parquet: column " + message):
        read_vehicle_log(path, read_vehicle_file(vehicle))
    _refused(path, vehicle, capsys)


def test_a_directory_given_as_the_log(vehicle, tmp_path, capsys):
    (tmp_path / "logs.csv").mkdir()
    assert "logs.csv: not a file (give a .csv or .parquet log)" in _refused(tmp_path / "logs.csv", vehicle, capsys)
