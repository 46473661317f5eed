"""ChunkedRecorder and atomic writes: chunking, decimation, dictionary columns, manifest.

The recorder is fed hand-made slot arrays whose values encode (step, slot),
so every row read back can be checked against where it came from.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.rundir import STEPS_DIR, chunk_name, read_manifest, time_order
from runner.sim.recorder import ChunkedRecorder
from sumo_net.files import write_atomically, write_json

CAPACITY = 3
STEP_S = 0.1
COLUMNS = {"value": np.dtype(np.float64), "flag": np.dtype(bool), "gear": np.dtype(np.int8)}
TRUCKS = ["truck_a", "truck_b", "truck_c", "truck_d"]


def _active(step: int) -> np.ndarray:
    """Slot 0 always, slot 1 on even steps, slot 2 from step 4 on."""
    return np.array([True, step % 2 == 0, step >= 4])


def _time(step: int) -> float:
    """SUMO's clock after the step: the first step ends at one step length."""
    return (step + 1) * STEP_S


def _feed(recorder: ChunkedRecorder, edge_names: list[str], n_steps: int) -> None:
    slots = np.arange(CAPACITY)
    for step in range(n_steps):
        if step == 3:
            edge_names.append("edge_late")  # a new edge seen mid-run
        if not recorder.wants(step):
            continue
        edge_code = np.array([0, 1, len(edge_names) - 1], dtype=np.int32)
        truck_code = np.array([0, 1, 3], dtype=np.int32)
        values = {
            "value": 100.0 * step + slots,
            "flag": slots == step % CAPACITY,
            "gear": (slots + step).astype(np.int8),
        }
        recorder.add(_time(step), _active(step), truck_code, edge_code, values)


def _recorder(tmp_path: Path, record_every: int, rows_per_chunk: int, edge_names: list[str]) -> ChunkedRecorder:
    return ChunkedRecorder(tmp_path, COLUMNS, CAPACITY, STEP_S, record_every, rows_per_chunk, TRUCKS, edge_names)


def _read_all(tmp_path: Path) -> pa.Table:
    names = read_manifest(tmp_path)["chunks"]
    return pa.concat_tables([pq.read_table(tmp_path / STEPS_DIR / n) for n in names])


def test_chunks_hold_the_occupied_slots_of_their_steps(tmp_path):
    edges = ["edge_0", "edge_1"]
    recorder = _recorder(tmp_path, record_every=1, rows_per_chunk=6, edge_names=edges)  # 2 steps per chunk
    _feed(recorder, edges, 9)
    recorder.close(status="complete")
    assert recorder.chunks == [chunk_name(k) for k in range(5)]  # 4 full chunks + the last step
    for k, name in enumerate(recorder.chunks):
        steps = [s for s in (2 * k, 2 * k + 1) if s < 9]
        table = pq.read_table(tmp_path / STEPS_DIR / name)
        assert table.num_rows == sum(_active(s).sum() for s in steps)
    rows = _read_all(tmp_path).to_pandas()
    # each chunk by truck (slot k holds truck code k here), each truck's rows in time order
    expected = [(s, slot) for k in range(5) for slot in range(CAPACITY) for s in (2 * k, 2 * k + 1)
                if s < 9 and _active(s)[slot]]
    np.testing.assert_array_equal(rows["t_s"], [_time(s) for s, _ in expected])
    np.testing.assert_array_equal(rows["slot"], [slot for _, slot in expected])
    np.testing.assert_array_equal(rows["value"], [100.0 * s + slot for s, slot in expected])
    np.testing.assert_array_equal(rows["flag"], [slot == s % CAPACITY for s, slot in expected])
    np.testing.assert_array_equal(rows["gear"], [slot + s for s, slot in expected])
    assert recorder.rows_written == len(expected)
    recorded = rows.iloc[time_order(rows["t_s"].to_numpy(), rows["slot"].to_numpy())]
    assert list(zip(recorded["t_s"], recorded["slot"])) == [(_time(s), slot) for s in range(9)
                                                          for slot in np.flatnonzero(_active(s))]


def test_columns_keep_their_dtypes_and_ids_are_dictionary_encoded(tmp_path):
    edges = ["edge_0", "edge_1"]
    recorder = _recorder(tmp_path, record_every=1, rows_per_chunk=6, edge_names=edges)
    _feed(recorder, edges, 9)
    recorder.close(status="complete")
    table = _read_all(tmp_path)
    assert table.schema.names == ["t_s", "truck_id", "slot", "edge", "value", "flag", "gear"]
    types = dict(zip(table.schema.names, table.schema.types))
    assert types["t_s"] == pa.float64() and types["slot"] == pa.int32()
    assert types["value"] == pa.float64() and types["flag"] == pa.bool_() and types["gear"] == pa.int8()
    assert pa.types.is_dictionary(types["truck_id"]) and pa.types.is_dictionary(types["edge"])
    rows = table.to_pandas()
    assert list(rows["truck_id"].cat.categories) == TRUCKS
    assert rows.groupby("slot")["truck_id"].agg(lambda s: set(s.astype(str))).to_dict() == {
        0: {"truck_a"}, 1: {"truck_b"}, 2: {"truck_d"}}
    # slot 2 enters at step 4, after "edge_late" was added: the dictionary grew with the run
    assert set(rows.loc[rows["slot"] == 2, "edge"].astype(str)) == {"edge_late"}
    assert set(rows.loc[rows["slot"] == 1, "edge"].astype(str)) == {"edge_1"}


def test_decimation_keeps_one_step_in_k(tmp_path):
    edges = ["edge_0", "edge_1"]
    recorder = _recorder(tmp_path, record_every=3, rows_per_chunk=6, edge_names=edges)
    assert [s for s in range(10) if recorder.wants(s)] == [0, 3, 6, 9]
    _feed(recorder, edges, 10)
    recorder.close(status="complete")
    rows = _read_all(tmp_path).to_pandas()
    assert sorted(set(rows["t_s"])) == [_time(s) for s in (0, 3, 6, 9)]
    assert len(rows) == sum(_active(s).sum() for s in (0, 3, 6, 9))


def test_manifest_lists_the_chunks_written_so_far_and_the_final_status(tmp_path):
    edges = ["edge_0", "edge_1"]
    recorder = _recorder(tmp_path, record_every=1, rows_per_chunk=6, edge_names=edges)
    _feed(recorder, edges, 5)  # chunks of steps (0, 1), (2, 3); handing over the second waits for the first
    manifest = read_manifest(tmp_path)
    assert manifest["status"] == "running" and manifest["chunks"][0] == chunk_name(0)
    rows_per_chunk = [_active(0).sum() + _active(1).sum(), _active(2).sum() + _active(3).sum()]
    assert manifest["rows"] == sum(rows_per_chunk[: len(manifest["chunks"])])
    assert manifest["record_every"] == 1 and manifest["step_s"] == STEP_S
    recorder.close(status="interrupted")  # step 4 is still buffered: it becomes the last chunk
    manifest = read_manifest(tmp_path)
    assert manifest["status"] == "interrupted" and len(manifest["chunks"]) == 3
    assert manifest["last_t_s"] == _time(4)
    assert manifest["rows"] == sum(_active(s).sum() for s in range(5))


def test_flush_with_nothing_buffered_writes_no_chunk_but_updates_the_manifest(tmp_path):
    recorder = _recorder(tmp_path, record_every=1, rows_per_chunk=6, edge_names=["e"])
    recorder.close(status="complete")
    manifest = read_manifest(tmp_path)
    assert manifest["status"] == "complete" and manifest["chunks"] == [] and manifest["last_t_s"] is None
    assert not (tmp_path / STEPS_DIR).exists() or not any((tmp_path / STEPS_DIR).iterdir())


def test_no_temporary_file_is_left_behind(tmp_path):
    edges = ["edge_0", "edge_1"]
    recorder = _recorder(tmp_path, record_every=1, rows_per_chunk=6, edge_names=edges)
    _feed(recorder, edges, 9)
    recorder.close(status="complete")
    assert sorted(p.name for p in tmp_path.rglob("*") if p.is_file() and p.name.startswith(".")) == []


def test_record_every_below_one_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="record_every must be >= 1, got 0"):
        _recorder(tmp_path, record_every=0, rows_per_chunk=6, edge_names=[])


def test_atomic_write_that_fails_keeps_the_old_file_and_leaves_no_temp(tmp_path):
    target = write_json(tmp_path / "state.json", {"version": 1})

    def broken(tmp: Path) -> None:
        tmp.write_text('{"version": 2, "half')
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomically(target, broken)
    assert json.loads(target.read_text()) == {"version": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["state.json"]


def test_atomic_write_goes_through_a_hidden_temp_file_beside_the_target(tmp_path):
    seen: list[Path] = []

    def write(tmp: Path) -> None:
        seen.append(tmp)
        assert not (tmp_path / "out.txt").exists()  # the target appears only by the rename
        tmp.write_text("done")

    write_atomically(tmp_path / "out.txt", write)
    assert seen[0].parent == tmp_path and seen[0].name == f".out.txt.tmp-{os.getpid()}"
    assert (tmp_path / "out.txt").read_text() == "done" and not seen[0].exists()
