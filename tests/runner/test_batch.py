"""Batch runs: every grid point once in worker processes (a pool or Dask), resumable, failures recorded, one dataset."""

from __future__ import annotations

import math
import multiprocessing
import os
import shutil
import signal
import socket
import time
from concurrent.futures import ProcessPoolExecutor

import pandas as pd
import pyarrow.dataset as ds
import pytest
from dask.distributed import LocalCluster

from analysis.rundir import (
    DATASET_DIR, RUN_COLUMN, SCENARIO_DIR, SUMMARY_FILE, batch_runs, chunk_paths, complete_run_dirs, completed_hash,
    dataset_part_name, dataset_partition, expand_run_dirs, load_summary, read_batch_steps, read_batch_summary,
    read_experiment, read_run_record, read_steps, remove_results,
)
from runner.execute.batch import BatchFailedError, dask_executor, execute_batch, is_complete, plan_batch, run_batch
from runner.cli.main import EXIT_BAD_INPUT, main
from small_runs import experiment_toml, start_massgrade

#: The tiny grid's settings (:func:`small_runs.experiment_toml`): two seeds, two trucks, 20 s.
TINY = {"name": "tiny", "seed": 5, "estimators": ("mffrls", "imm_ckf"), "run": {"duration_s": 20.0},
        "fleet": {"n_trucks": 2}, "scoring": {"warmup_s": 0.0, "converged_window_s": 5.0}, "grid": {"seed": [1, 2]}}


def _tiny(**changes) -> str:
    """The tiny experiment's file text with ``changes`` to its settings."""
    return experiment_toml(**{**TINY, **changes})


_ORDER = [RUN_COLUMN, "estimator", "quantity", "truck_id"]


def _sorted(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.assign(**{RUN_COLUMN: frame[RUN_COLUMN].astype(str)})
    return frame.sort_values(_ORDER).reset_index(drop=True)


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("batch") / "tiny.toml"
    path.write_text(_tiny())
    return path


@pytest.fixture(scope="module")
def pool():
    """One pool of two spawned workers for the module's batches (spawning costs seconds each time)."""
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as executor:
        yield executor


@pytest.fixture(scope="module")
def pool_batch(tiny_file, pool, tmp_path_factory):
    """The tiny grid (two seeds) run in the process pool."""
    out = tmp_path_factory.mktemp("pool")
    items = plan_batch([str(tiny_file)], None, out)
    return out, items, execute_batch(items, out, executor=pool)


@pytest.mark.sumo
def test_plan_names_one_directory_per_grid_point_and_refuses_shared_ones(tiny_file, tmp_path):
    items = plan_batch([str(tiny_file)], None, tmp_path)
    assert [i.name for i in items] == ["tiny-seed1", "tiny-seed2"]
    assert [i.run_dir for i in items] == [tmp_path / "tiny-seed1", tmp_path / "tiny-seed2"]
    assert [i.experiment.seed for i in plan_batch([str(tiny_file)], [3, 4, 5], tmp_path)] == [3, 4, 5]
    with pytest.raises(ValueError, match="share the directory 'tiny-seed1'"):
        plan_batch([str(tiny_file), str(tiny_file)], None, tmp_path)
    (tmp_path / "tiny-seed2").mkdir()
    (tmp_path / "tiny-seed2" / "notes.txt").write_text("not a run")
    with pytest.raises(ValueError, match="tiny-seed2: exists and is not a massgrade run directory"):
        execute_batch(items, tmp_path)
    assert (tmp_path / "tiny-seed2" / "notes.txt").is_file() and not (tmp_path / "tiny-seed1").exists()


@pytest.mark.sumo
def test_batch_runs_every_point_and_pools_their_summaries(pool_batch):
    out, items, outcome = pool_batch
    assert outcome.ran == ["tiny-seed1", "tiny-seed2"] and not outcome.failures and not outcome.skipped
    assert all(is_complete(i) for i in items)
    for item in items:
        assert completed_hash(item.run_dir) == item.experiment.config_hash
        recorded = read_experiment(item.run_dir)
        assert recorded["grid_point"] == {"seed": item.experiment.seed}
    pooled = load_summary(out)
    assert pooled.columns[0] == RUN_COLUMN == "run"  # the name the README promises
    for item in items:
        own = load_summary(item.run_dir)
        mine = pooled[pooled[RUN_COLUMN] == item.name].drop(columns=RUN_COLUMN).reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, own)
    # different seeds draw different fleets or noise: the two runs' scores differ
    by_run = [g.sort_values(["estimator", "quantity", "truck_id"])["rmse"].to_numpy()
              for _, g in pooled.groupby(RUN_COLUMN)]
    assert not (by_run[0] == by_run[1]).all()
    assert batch_runs(out)[[RUN_COLUMN, "status"]].values.tolist() == [["tiny-seed1", "complete"],
                                                                      ["tiny-seed2", "complete"]]


@pytest.mark.sumo
def test_the_dataset_reads_back_the_pooled_summary_and_every_step(pool_batch, capsys):
    out, items, _ = pool_batch
    pooled = load_summary(out)
    pd.testing.assert_frame_equal(_sorted(read_batch_summary(out)), _sorted(pooled))
    plain = ds.dataset(out / DATASET_DIR / "summary", partitioning="hive").to_table().to_pandas()
    assert sorted(plain[RUN_COLUMN].unique()) == ["tiny-seed1", "tiny-seed2"] and len(plain) == len(pooled)

    steps = read_batch_steps(out, columns=["t_s", "truck_id", "mffrls.mass_kg"])
    assert list(steps.columns) == [RUN_COLUMN, "t_s", "truck_id", "mffrls.mass_kg"]
    for item in items:
        own = read_steps(item.run_dir, columns=["t_s", "mffrls.mass_kg"])
        mine = steps[steps[RUN_COLUMN] == item.name]
        assert len(mine) == len(own) > 0
        assert (mine["mffrls.mass_kg"].to_numpy() == own["mffrls.mass_kg"].to_numpy()).all()
        for k, chunk in enumerate(chunk_paths(item.run_dir)):  # hard links: no second copy on disk
            assert os.path.samefile(chunk, dataset_partition(out, "steps", item.name) / dataset_part_name(k))
    one = read_batch_steps(out, columns=["t_s"], runs=["tiny-seed2"])
    assert set(one[RUN_COLUMN]) == {"tiny-seed2"} and len(one) == len(read_steps(items[1].run_dir, columns=["t_s"]))
    with pytest.raises(ValueError, match=r"no complete run 'tiny-seed9'.*tiny-seed1, tiny-seed2"):
        read_batch_steps(out, runs=["tiny-seed9"])
    with pytest.raises(ValueError, match="no column 'mass'"):
        read_batch_steps(out, columns=["mass"])
    assert complete_run_dirs(out) == [i.run_dir for i in items]
    assert expand_run_dirs([out, items[0].run_dir]) == [items[0].run_dir, items[1].run_dir, items[0].run_dir]
    assert main(["scores", str(out)]) == EXIT_BAD_INPUT  # one-run commands name the batch's runs
    assert (f"{out} is a batch directory, not a run directory: give one of its runs (tiny-seed1, tiny-seed2)"
            in capsys.readouterr().err)


@pytest.mark.sumo
def test_a_failing_run_is_recorded_and_the_others_complete(tiny_file, pool, tmp_path, capsys):
    experiment = tmp_path / "fails.toml"
    experiment.write_text(_tiny(grid={"seed": [1], "run.sumo_options": [[], ["--no-such-option", "1"]]}))
    out = tmp_path / "out"
    assert main(["batch", str(experiment), "--out", str(out), "--workers", "2"]) == 1
    printed = capsys.readouterr().out
    bad, good = "tiny-seed1-sumo_options_--no-such-option_1", "tiny-seed1-sumo_options_empty"
    assert "1 of 2 runs failed" in printed and f"{bad}: TraCIException" in printed
    record = read_run_record(out / bad)
    assert record["status"] == "failed" and "TraCIException" in record["error"]
    assert "Traceback" in record["traceback"] and "start_simulation" in record["traceback"]
    assert read_run_record(out / good)["status"] == "complete"
    assert set(load_summary(out)[RUN_COLUMN]) == {good}
    assert dict(batch_runs(out)[[RUN_COLUMN, "status"]].values) == {good: "complete", bad: "failed"}
    # run again: the complete run is kept, the failed one tried again (and fails again)
    with pytest.raises(BatchFailedError, match=f"1 run\\(s\\) failed: {bad}: TraCIException"):
        run_batch(plan_batch([str(experiment)], None, out), out, executor=pool)


@pytest.mark.sumo
def test_resume_skips_complete_runs_and_reruns_half_done_and_edited_ones(pool_batch, pool, tiny_file, tmp_path):
    source, _, first = pool_batch
    out = tmp_path / "copy"
    shutil.copytree(source, out)
    items = plan_batch([str(tiny_file)], None, out)
    stamps = {i.name: (i.run_dir / SUMMARY_FILE).stat().st_mtime_ns for i in items}

    again = execute_batch(items, out)
    assert again.skipped == ["tiny-seed1", "tiny-seed2"] and again.ran == [] and again.changed == []
    assert stamps == {i.name: (i.run_dir / SUMMARY_FILE).stat().st_mtime_ns for i in items}
    pd.testing.assert_frame_equal(again.summary, first.summary)

    # what a kill leaves: experiment, scenario, some chunks, no run.json / summary
    remove_results(items[1].run_dir)
    (items[1].run_dir / "stale-file").write_text("from the killed run")
    restarted = execute_batch(items, out, executor=pool)
    assert restarted.ran == ["tiny-seed2"] and restarted.skipped == ["tiny-seed1"] and restarted.changed == []
    assert not (items[1].run_dir / "stale-file").exists()
    pd.testing.assert_frame_equal(restarted.summary, first.summary)  # a clean restart is bit-identical

    edited = tmp_path / "tiny.toml"
    edited.write_text(_tiny(run={"duration_s": 15.0}))
    items = plan_batch([str(edited)], [2, 3], out)
    changed = execute_batch(items, out, executor=pool)
    assert changed.changed == ["tiny-seed2"] and changed.ran == ["tiny-seed2", "tiny-seed3"]
    assert all(completed_hash(i.run_dir) == i.experiment.config_hash for i in items)
    assert read_run_record(items[0].run_dir)["simulated_s"] <= 15.0 + 1e-9
    # the dataset and the pooled summary cover this batch's runs only
    assert sorted(read_batch_summary(out)[RUN_COLUMN].unique()) == ["tiny-seed2", "tiny-seed3"]
    assert sorted((out / DATASET_DIR / "steps").iterdir()) == [dataset_partition(out, "steps", name)
                                                                for name in ("tiny-seed2", "tiny-seed3")]


@pytest.mark.sumo
def test_a_dask_cluster_gives_the_same_summary_as_the_process_pool(pool_batch, tiny_file, tmp_path, capsys):
    _, _, pooled = pool_batch
    out = tmp_path / "dask"
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cluster:
        assert main(["batch", str(tiny_file), "--out", str(out), "--scheduler", cluster.scheduler_address]) == 0
    assert f"2 runs on Dask scheduler {cluster.scheduler_address}" in capsys.readouterr().out
    pd.testing.assert_frame_equal(load_summary(out), pooled.summary)  # bit-identical


@pytest.mark.sumo
def test_a_dask_cluster_with_threaded_workers_is_refused():
    with (LocalCluster(n_workers=1, processes=False, threads_per_worker=2, dashboard_address=None) as cluster,
          pytest.raises(ValueError, match=r"several threads.*--nthreads 1"),
          dask_executor(cluster.scheduler_address)):
        pass


@pytest.mark.sumo
def test_a_scheduler_address_where_none_listens_is_a_one_line_error():
    with socket.socket() as probe:  # a port nothing listens on once the probe is closed
        probe.bind(("127.0.0.1", 0))
        address = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    with (pytest.raises(ValueError, match=f"--scheduler {address}: no Dask scheduler answers there"),
          dask_executor(address, connect_timeout_s=2.0)):
        pass


@pytest.mark.sumo
def test_a_terminated_batch_keeps_its_complete_runs_and_resumes(pool, tmp_path):
    experiment = tmp_path / "three.toml"
    experiment.write_text(_tiny(grid={"seed": [1, 2, 3]}))
    out = tmp_path / "out"
    batch = start_massgrade("batch", str(experiment), "--out", str(out), "--workers", "1")
    first = out / "tiny-seed1"
    deadline = time.monotonic() + 120
    while completed_hash(first) is None and batch.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    batch.send_signal(signal.SIGTERM)
    _, err = batch.communicate(timeout=120)
    assert batch.returncode == 130 and "the same command resumes it" in err
    kept = [i for i in plan_batch([str(experiment)], None, out) if is_complete(i)]
    assert 1 <= len(kept) < 3  # the first run, perhaps the one in flight; not the last
    resumed = execute_batch(plan_batch([str(experiment)], None, out), out, executor=pool)
    assert resumed.skipped == [i.name for i in kept] and len(resumed.ran) == 3 - len(kept)
    assert not resumed.failures and set(resumed.summary[RUN_COLUMN]) == {"tiny-seed1", "tiny-seed2", "tiny-seed3"}


@pytest.mark.sumo
def test_an_experiment_runs_on_a_users_own_net(straight_grade_net, pool, tmp_path):
    grade = 0.04
    shutil.copy(straight_grade_net(grade), tmp_path / "grade.net.xml")
    experiment = tmp_path / "own.toml"
    experiment.write_text(_tiny(name="own", grid={"seed": [1]},
                                network={"net": "grade.net.xml", "routes": {"climb": ["climb"]}}))
    out = tmp_path / "out"
    outcome = execute_batch(plan_batch([str(experiment)], None, out), out, executor=pool)
    assert not outcome.failures and outcome.ran == ["own-seed1"]
    run_dir = out / "own-seed1"
    steps = read_steps(run_dir, columns=["true.slope_rad", "truck_id"])
    assert steps["truck_id"].nunique() == 2 and len(steps) > 100
    assert abs(steps["true.slope_rad"] - math.atan(grade)).max() < 1e-6  # SUMO's getSlope on the user's grade
    truth = pd.read_csv(run_dir / SCENARIO_DIR / "grade.truth.csv")
    assert set(truth["route"]) == {"climb"} and abs(truth["grade_pct"] - 100 * grade).max() < 1e-9
    geometry = pd.read_csv(run_dir / SCENARIO_DIR / "grade.geometry.csv")
    assert geometry[["route", "route_class", "loop"]].values.tolist() == [["climb", "user", False]]
    assert set(outcome.summary["route"]) == {"climb"}


@pytest.mark.sumo
def test_runs_with_different_estimators_read_back_as_one_dataset_with_the_union_of_columns(pool, tmp_path):
    experiment = tmp_path / "variants.toml"
    experiment.write_text(_tiny(grid={"seed": [1], "estimators": [[{"name": "a", "kind": "mffrls"}],
                                                                  [{"name": "b", "kind": "ffrls"}]]}))
    out = tmp_path / "out"
    outcome = execute_batch(plan_batch([str(experiment)], None, out), out, executor=pool)
    assert not outcome.failures and len(outcome.ran) == 2
    steps = read_batch_steps(out, columns=["t_s", "a.mass_kg", "b.mass_kg"])
    for name, present, absent in zip(outcome.ran, ("a.mass_kg", "b.mass_kg"), ("b.mass_kg", "a.mass_kg")):
        rows = steps[steps[RUN_COLUMN] == name]
        assert len(rows) == len(read_steps(out / name, columns=["t_s"])) > 0
        assert rows[present].notna().any() and rows[absent].isna().all()
    assert set(read_batch_summary(out)["estimator"]) == {"a", "b"}
