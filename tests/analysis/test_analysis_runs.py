"""analysis.rundir's readers: only the chunks the manifest lists are the run; missing files are named."""

from __future__ import annotations

from itertools import chain

import pandas as pd
import pytest

from analysis.rundir import (
    MANIFEST_FILE, RUN_FILE, STEPS_DIR, TRUCKS_FILE, chunk_name, chunk_paths, partition_trucks, read_manifest,
    read_run_record, read_steps, read_trucks, step_columns, truck_groups, truck_row_counts, write_manifest,
)


def test_chunk_paths_are_the_manifest_chunks_in_order_not_temp_or_unlisted_files(hand_made_run):
    assert [p.name for p in chunk_paths(hand_made_run)] == [chunk_name(k) for k in range(3)]
    assert all(p.parent == hand_made_run / STEPS_DIR for p in chunk_paths(hand_made_run))


def test_read_steps_concatenates_the_listed_chunks_with_categorical_ids(hand_made_run):
    steps = read_steps(hand_made_run)
    assert len(steps) == 200  # the unlisted 5-row chunk is not read
    assert steps.groupby("truck_id", observed=True)["t_s"].agg(lambda t: t.is_monotonic_increasing).all()
    assert isinstance(steps["truck_id"].dtype, pd.CategoricalDtype)
    assert isinstance(steps["edge"].dtype, pd.CategoricalDtype)
    assert steps.groupby("truck_id", observed=True).size().to_dict() == {"truck_a": 100, "truck_b": 100}


def test_read_steps_reads_only_the_columns_asked_for(hand_made_run):
    steps = read_steps(hand_made_run, ["t_s", "m1.mass_kg"])
    assert list(steps.columns) == ["t_s", "m1.mass_kg"] and len(steps) == 200


def test_step_columns_come_from_the_first_chunk(hand_made_run):
    columns = step_columns(hand_made_run)
    assert columns[:4] == ["t_s", "truck_id", "slot", "edge"] and "s1.slope_rad" in columns


def test_a_run_without_chunks_reads_as_an_empty_table(hand_made_run):
    manifest = read_manifest(hand_made_run)
    write_manifest(hand_made_run, manifest["status"], [], 0, None, manifest["record_every"], manifest["step_s"])
    assert read_steps(hand_made_run, ["t_s"]).empty and list(read_steps(hand_made_run, ["t_s"]).columns) == ["t_s"]
    assert step_columns(hand_made_run) == []


def test_the_readers_name_the_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=str(tmp_path / RUN_FILE)):
        read_run_record(tmp_path)
    with pytest.raises(FileNotFoundError, match=str(tmp_path / TRUCKS_FILE)):
        read_trucks(tmp_path)
    with pytest.raises(FileNotFoundError, match=str(tmp_path / MANIFEST_FILE)):
        read_steps(tmp_path)


def test_read_trucks_gives_the_truck_table(hand_made_run):
    trucks = read_trucks(hand_made_run)
    assert list(trucks["truck_id"]) == ["truck_a", "truck_b"]
    assert list(trucks["mass_true_kg"]) == [10_000.0, 20_000.0]


def test_truck_row_counts_count_each_trucks_rows_in_truck_id_order(hand_made_run):
    counts = truck_row_counts(hand_made_run)
    assert counts.to_dict() == {"truck_a": 100, "truck_b": 100} and list(counts.index) == ["truck_a", "truck_b"]
    assert counts.sum() == len(read_steps(hand_made_run, ["t_s"]))


def test_partition_keeps_whole_trucks_in_order_within_the_row_limit():
    rows = pd.Series({"a": 5, "b": 3, "c": 4, "d": 10, "e": 1})
    assert partition_trucks(rows, 8) == [["a", "b"], ["c"], ["d"], ["e"]]  # d alone although above the limit
    assert partition_trucks(rows, 100) == [["a", "b", "c", "d", "e"]]
    assert partition_trucks(rows.iloc[:0], 8) == []
    with pytest.raises(ValueError, match="max_rows = 0 must be an integer >= 1"):
        partition_trucks(rows, 0)


@pytest.mark.sumo
def test_reading_a_group_of_trucks_gives_exactly_their_rows_in_recorded_order(tiny_run):
    everything = read_steps(tiny_run, ["t_s", "truck_id", "edge", "imm_ckf.slope_rad"])
    groups = truck_groups(tiny_run, max_rows=700)
    assert len(groups) >= 3
    assert sorted(chain.from_iterable(groups)) == sorted(everything["truck_id"].astype(str).unique())
    assert truck_groups(tiny_run) == [list(truck_row_counts(tiny_run).index)]  # a small run is one group
    for group in groups:
        part = read_steps(tiny_run, ["t_s", "truck_id", "edge", "imm_ckf.slope_rad"], trucks=group)
        expected = everything[everything["truck_id"].astype(str).isin(group)].reset_index(drop=True)
        pd.testing.assert_frame_equal(part.astype({"truck_id": str, "edge": str}),
                                      expected.astype({"truck_id": str, "edge": str}), check_exact=True)
