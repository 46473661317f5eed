"""The shared pass and the chunk layout change no result: one pass = separate passes = one plain read, and a
truck is scored the same whether its rows lie in one chunk or span many."""

from __future__ import annotations

import shutil
from itertools import pairwise

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from analysis.maps.maps import MapPass, run_map
from analysis.metrics.samples import read_scored, scan_scored, scored_variants
from analysis.metrics.scores import ConditionPass, score_run
from analysis.metrics.summary import summarize_run
from analysis.rundir import (
    MANIFEST_FILE, STEPS_DIR, StepChunks, chunk_paths, read_manifest, write_chunk, write_manifest,
)

pytestmark = pytest.mark.sumo
VARIANTS = ["imm_ckf", "ckf_kinematic", "mffrls"]


def _relaid(run_dir, out, pieces_of) -> None:
    """A copy of ``run_dir`` whose steps are re-chunked: ``pieces_of(table)`` = the tables of the new chunks."""
    shutil.copytree(run_dir, out, ignore=shutil.ignore_patterns(STEPS_DIR, MANIFEST_FILE, "maps*"))
    steps = pa.concat_tables([pq.read_table(path) for path in chunk_paths(run_dir)])
    manifest = read_manifest(run_dir)
    names = [write_chunk(out, k, table) for k, table in enumerate(pieces_of(steps))]
    write_manifest(out, manifest["status"], names, steps.num_rows, manifest["last_t_s"], manifest["record_every"],
                   manifest["step_s"])


def _time_slices(steps: pa.Table, n: int) -> list[pa.Table]:
    edges = np.quantile(steps["t_s"].to_numpy(), np.linspace(0, 1, n + 1))[1:-1]
    t = steps["t_s"]
    bounds = [-np.inf, *edges, np.inf]
    return [steps.filter(pc.and_(pc.greater_equal(t, lo), pc.less(t, hi))) for lo, hi in pairwise(bounds)]


def _one_truck_alone(steps: pa.Table) -> list[pa.Table]:
    """The first truck's rows all in chunk 0, every other truck's over three time slices."""
    first = steps["truck_id"][0]
    alone = pc.equal(steps["truck_id"].cast(pa.string()), pa.scalar(str(first)))
    return [steps.filter(alone), *_time_slices(steps.filter(pc.invert(alone)), 3)]


@pytest.fixture(scope="module")
def layouts(tiny_run, tmp_path_factory):
    """The tiny run as recorded, in one chunk, in six time slices, and with one truck alone in its chunk."""
    root = tmp_path_factory.mktemp("layouts")
    runs = {"recorded": tiny_run}
    for name, split in (("one_chunk", lambda s: [s]), ("six_slices", lambda s: _time_slices(s, 6)),
                        ("one_truck_alone", _one_truck_alone)):
        _relaid(tiny_run, root / name, split)
        runs[name] = root / name
    return runs


def test_the_layouts_differ_as_meant(layouts):
    counts = {name: len(chunk_paths(run)) for name, run in layouts.items()}
    assert counts["one_chunk"] == 1 and counts["six_slices"] == 6 and counts["one_truck_alone"] == 4
    alone = StepChunks(layouts["one_truck_alone"])
    first = str(pq.read_table(chunk_paths(layouts["one_truck_alone"])[0], columns=["truck_id"])["truck_id"][0])
    assert [bool(groups) for groups in alone.row_groups([first])] == [True, False, False, False]


def test_a_truck_is_scored_the_same_in_one_chunk_or_across_many(layouts):
    summaries = {name: summarize_run(run, max_rows=700) for name, run in layouts.items()}
    scores = {name: score_run(run, VARIANTS, seed=1, max_rows=700, summary=summaries[name])
              for name, run in layouts.items()}
    for name in layouts:
        pd.testing.assert_frame_equal(summaries[name], summaries["recorded"], check_exact=True)
        for part in ("truck_conditions", "fleet"):  # per truck, and means over trucks
            pd.testing.assert_frame_equal(getattr(scores[name], part), getattr(scores["recorded"], part),
                                          check_exact=True)
        # pooled over samples: the rows of a truck group come in another order, so sums may differ in the last bits
        pd.testing.assert_frame_equal(scores[name].conditions, scores["recorded"].conditions, check_exact=False,
                                      rtol=1e-12, atol=0)
    assert len(summaries["recorded"]) > 0


def test_the_reports_shared_pass_equals_separate_passes_and_one_plain_read(tiny_run, tmp_path):
    summary = summarize_run(tiny_run)
    conditions = ConditionPass(scored_variants(tiny_run, VARIANTS))
    mapped = MapPass(tiny_run, estimators=["imm_ckf", "ckf_kinematic"])
    scan_scored(tiny_run, [conditions, mapped], VARIANTS, max_rows=700)  # one pass, several truck groups
    shared = conditions.scores(tiny_run, summary, seed=1)
    shared_map = mapped.write(tmp_path / "shared", per_estimator=False)

    separate = score_run(tiny_run, VARIANTS, seed=1, summary=summary, max_rows=700)
    alone = MapPass(tiny_run, estimators=["imm_ckf", "ckf_kinematic"])
    scan_scored(tiny_run, [alone], ["imm_ckf", "ckf_kinematic"], max_rows=700)  # its own pass, the same groups
    separate_map = alone.write(tmp_path / "separate", per_estimator=False)
    whole_map = run_map(tiny_run, estimators=["imm_ckf", "ckf_kinematic"], out_dir=tmp_path / "whole",
                        per_estimator=False)  # the tiny run is one truck group
    plain = ConditionPass(scored_variants(tiny_run, VARIANTS))
    plain_map = MapPass(tiny_run, estimators=["imm_ckf", "ckf_kinematic"])
    whole = read_scored(tiny_run, [*ConditionPass.columns, *MapPass.columns], VARIANTS)  # every row at once
    plain.add(whole)
    plain_map.add(whole)
    plain_scores = plain.scores(tiny_run, summary, seed=1)
    plain_tables = plain_map.write(tmp_path / "plain", per_estimator=False)

    for part in ("truck_conditions", "fleet", "conditions"):  # the same truck groups, the same sums
        pd.testing.assert_frame_equal(getattr(shared, part), getattr(separate, part), check_exact=True)
        # one read of every truck: a mean over a group's samples may differ in its last bits
        pd.testing.assert_frame_equal(getattr(shared, part), getattr(plain_scores, part), check_exact=False,
                                      rtol=1e-12, atol=0)
    for part in ("edges", "route_edges", "segments"):
        pd.testing.assert_frame_equal(getattr(shared_map, part), getattr(separate_map, part), check_exact=True)
        pd.testing.assert_frame_equal(getattr(whole_map, part), getattr(plain_tables, part), check_exact=True)
        # merged from the groups' sums: equal up to the order of summation
        pd.testing.assert_frame_equal(getattr(shared_map, part), getattr(plain_tables, part), check_exact=False,
                                      rtol=1e-12, atol=0)
    assert (shared_map.edges["n_samples"] > 0).any() and len(shared.truck_conditions) > 0
