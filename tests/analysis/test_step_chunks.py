"""The step-chunk layout: sorted by truck, row groups of whole trucks with statistics, reads that prune."""

from __future__ import annotations

from itertools import chain

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.rundir import (
    STEPS_DIR, StepChunks, chunk_name, read_steps, time_order, truck_groups, write_chunk, write_manifest,
)

TRUCKS = [f"truck_{k:02d}" for k in range(12)]


def _chunk(steps: range, present: list[int]) -> pa.Table:
    """Rows of the trucks ``present`` (codes, in slot order) at every step, in recorded order (time, slot)."""
    t = np.repeat(np.asarray(steps, dtype=float), len(present))
    codes = np.tile(np.asarray(present, dtype=np.int32), len(steps))
    return pa.table({
        "t_s": t,
        "truck_id": pa.DictionaryArray.from_arrays(pa.array(codes), pa.array(TRUCKS)),
        "slot": np.tile(np.arange(len(present), dtype=np.int32), len(steps)),
        "value": 1000.0 * codes + t,
    })


@pytest.fixture
def many_trucks(tmp_path, monkeypatch):
    """Three chunks: every truck in the first, the even ones in the second, truck_05 alone in the third;
    row groups of at least 25 rows (5 steps of 5 trucks)."""
    monkeypatch.setattr("analysis.rundir.steps.ROW_GROUP_ROWS", 25)
    run_dir = tmp_path / "run"
    tables = [_chunk(range(0, 5), list(range(12))), _chunk(range(5, 10), list(range(0, 12, 2))),
              _chunk(range(10, 30), [5])]
    names = [write_chunk(run_dir, k, table) for k, table in enumerate(tables)]
    write_manifest(run_dir, "complete", names, sum(t.num_rows for t in tables), 29.0, 1, 1.0)
    return run_dir, pa.concat_tables(tables).to_pandas()


def test_a_chunk_is_sorted_by_truck_in_row_groups_of_whole_trucks_with_their_id_range(many_trucks):
    run_dir, _ = many_trucks
    first = pq.ParquetFile(run_dir / STEPS_DIR / chunk_name(0))
    rows = first.read().to_pandas()
    assert list(rows["truck_id"].astype(str)) == [name for name in TRUCKS for _ in range(5)]
    assert (rows.groupby("truck_id", observed=True)["t_s"].agg(lambda t: t.is_monotonic_increasing)).all()
    sizes = [first.metadata.row_group(k).num_rows for k in range(first.metadata.num_row_groups)]
    assert sizes == [25, 25, 10]  # 5 trucks of 5 rows, 5 more, the last 2
    stats = [first.metadata.row_group(k).column(1).statistics for k in range(3)]
    ranges = [(s.min, s.max) for s in stats]
    assert ranges == [("truck_00", "truck_04"), ("truck_05", "truck_09"), ("truck_10", "truck_11")]


def test_time_order_gives_back_the_recorded_rows(many_trucks):
    run_dir, recorded = many_trucks
    laid_out = read_steps(run_dir)
    restored = laid_out.iloc[time_order(laid_out["t_s"].to_numpy(), laid_out["slot"].to_numpy())]
    pd.testing.assert_frame_equal(restored.reset_index(drop=True).astype({"truck_id": str}),
                                  recorded.astype({"truck_id": str}), check_exact=True)


def test_reading_trucks_reads_only_the_row_groups_that_hold_them(many_trucks):
    run_dir, recorded = many_trucks
    chunks = StepChunks(run_dir)
    assert chunks.row_groups(["truck_05"]) == [[1], [0], [0]]
    # chunk 1 holds the even trucks, in row groups 00-08 and 10: neither can hold truck_09 or truck_11
    assert chunks.row_groups(["truck_10"]) == [[2], [1], []]
    assert chunks.row_groups(["truck_09", "truck_11"]) == [[1, 2], [], []]
    assert chunks.row_groups(None) == [[0, 1, 2], [0, 1], [0]]
    for trucks in (["truck_05"], ["truck_04", "truck_05"], ["truck_11"], ["truck_03", "truck_10"]):
        part = chunks.read(["t_s", "truck_id", "value"], trucks)
        plain = recorded[recorded["truck_id"].astype(str).isin(trucks)]
        assert len(part) == len(plain) > 0
        key = ["truck_id", "t_s"]
        pd.testing.assert_frame_equal(
            part.astype({"truck_id": str}).sort_values(key).reset_index(drop=True),
            plain[["t_s", "truck_id", "value"]].astype({"truck_id": str}).sort_values(key).reset_index(drop=True))


def test_truck_groups_are_consecutive_in_id_order_and_read_every_row_once(many_trucks):
    run_dir, recorded = many_trucks
    groups = truck_groups(run_dir, max_rows=30)
    assert list(chain.from_iterable(groups)) == TRUCKS and len(groups) > 3
    parts = [read_steps(run_dir, ["t_s", "truck_id", "value"], trucks=group) for group in groups]
    assert sum(map(len, parts)) == len(recorded)
    assert all(set(part["truck_id"].astype(str)) == set(group) for part, group in zip(parts, groups))


def test_a_chunk_in_time_order_written_before_the_layout_reads_the_same(tmp_path):
    run_dir = tmp_path / "old"
    table = _chunk(range(0, 4), [3, 1, 2])
    (run_dir / STEPS_DIR).mkdir(parents=True)
    pq.write_table(table, run_dir / STEPS_DIR / chunk_name(0), row_group_size=5)
    write_manifest(run_dir, "complete", [chunk_name(0)], table.num_rows, 3.0, 1, 1.0)
    chunks = StepChunks(run_dir)
    assert chunks.row_groups(["truck_01"]) == [[0, 1, 2]]  # no truck order: every row group may hold it
    part = chunks.read(["t_s", "value"], ["truck_01"])
    np.testing.assert_array_equal(part["value"], 1000.0 + np.arange(4.0))
    assert list(chunks.row_counts().index) == ["truck_01", "truck_02", "truck_03"]
