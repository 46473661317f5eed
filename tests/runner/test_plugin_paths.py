"""A user's estimator in a scratch package, named by import path, on every path: run, batch (spawned and
Dask workers), replay, estimate, compare, the kinds listing; its bad spellings are one-line errors."""

import sys

import numpy as np
import pandas as pd
import pytest
from dask.distributed import LocalCluster

from analysis.rundir import load_summary, read_experiment, read_steps, read_trucks
from estimators.testing import CHECKS, check_estimator
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.execute.batch import dask_executor, execute_batch, plan_batch, run_item
from runner.logs.export import export_truck

PLUGIN = "user_plugin.smoothed:SmoothedSlope"
EXPERIMENT = f"""
name = "plugin"
seed = 3
[run]
duration_s = 60.0
[fleet]
n_trucks = 2
[scoring]
warmup_s = 10.0
converged_window_s = 10.0
[[estimators]]
name = "mffrls"
kind = "mffrls"
[[estimators]]
name = "ckf_kinematic_tuned"
kind = "ckf_kinematic"
preset = "tuned"
[[estimators]]
name = "smoothed"
kind = "{PLUGIN}"
params = {{ time_constant_s = 3.0 }}
"""


@pytest.fixture(scope="module")
def workdir(plugin_package, tmp_path_factory):
    """The user's working directory: the package ``user_plugin`` and ``experiment.toml``; the tests run in it."""
    directory = tmp_path_factory.mktemp("user")
    plugin_package(directory, "user_plugin")
    (directory / "experiment.toml").write_text(EXPERIMENT)
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(directory)
        yield directory


@pytest.fixture(scope="module")
def run_dir(workdir):
    assert main(["run", "experiment.toml", "--out", "run", "--quiet"]) == 0
    return workdir / "run"


def _slope_rows(summary: pd.DataFrame, name: str) -> pd.DataFrame:
    return summary[(summary["estimator"] == name) & (summary["quantity"] == "slope")]


def test_run_records_and_scores_the_users_estimator(run_dir):
    summary = load_summary(run_dir)
    mine = _slope_rows(summary, "smoothed")
    assert len(mine) == 2 and set(mine["kind"]) == {PLUGIN}
    assert np.isfinite(mine["rmse"]).all() and (mine["rmse"] < 5.0).all()  # deg: an estimate, not noise
    steps = read_steps(run_dir, ["smoothed.slope_rad", "smoothed.updated", "true.slope_rad"])
    assert steps["smoothed.updated"].mean() > 0.5
    recorded = {v["name"]: v for v in read_experiment(run_dir)["estimators"]}
    assert recorded["smoothed"]["params"] == {"time_constant_s": 3.0} and recorded["smoothed"]["kind"] == PLUGIN
    assert recorded["ckf_kinematic_tuned"]["preset"] == "tuned"
    assert recorded["ckf_kinematic_tuned"]["params"]["process_noise_basis"] == "second"
    smoothed = sys.modules["user_plugin.smoothed"]
    assert check_estimator(smoothed.SmoothedSlope, {"time_constant_s": 3.0}) == list(CHECKS)


def test_batch_on_two_spawned_workers_runs_the_users_estimator(workdir):
    grid = workdir / "grid.toml"
    grid.write_text(EXPERIMENT + "\n[grid]\nseed = [1, 2]\n")
    assert main(["batch", str(grid), "--out", "batch", "--workers", "2"]) == 0
    pooled = load_summary(workdir / "batch")
    assert sorted(set(_slope_rows(pooled, "smoothed")["run"])) == ["plugin-seed1", "plugin-seed2"]


def test_dask_workers_started_elsewhere_import_the_users_estimator(workdir, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    with pytest.MonkeyPatch.context() as patch:  # the worker starts with neither cwd nor sys.path of the plugin
        patch.chdir(elsewhere)
        patch.setattr(sys, "path", [p for p in sys.path if p != str(workdir)])
        cluster = LocalCluster(n_workers=1, processes=True, threads_per_worker=1, dashboard_address=None)
    try:
        items = plan_batch([str(workdir / "experiment.toml")], None, tmp_path / "dask")
        with dask_executor(cluster.scheduler_address) as executor:
            failure = executor.submit(run_item, items[0]).result()  # without the batch's plugin directories
            assert "module 'user_plugin.smoothed' does not import" in failure.error
            outcome = execute_batch(items, tmp_path / "dask", executor=executor)
    finally:
        cluster.close()
    assert not outcome.failures and len(_slope_rows(outcome.summary, "smoothed")) == 2


def test_replay_reproduces_the_users_estimator_bit_for_bit(run_dir, capsys):
    assert main(["replay", str(run_dir), "--out", "replay"]) == 0
    printed = capsys.readouterr().out
    assert "3 variant(s) as recorded: mffrls, ckf_kinematic_tuned, smoothed" in printed
    assert "every estimate of these is bit-identical to the recording" in printed


def test_estimate_runs_the_users_estimator_on_a_vehicle_log(run_dir, workdir):
    truck = str(read_trucks(run_dir)["truck_id"].iloc[0])
    log_path, vehicle_path = export_truck(run_dir, truck, workdir / "export")
    assert main(["estimate", str(log_path), "--vehicle", str(vehicle_path), "--estimators", "experiment.toml",
                 "--out", "estimate"]) == 0
    estimates = pd.read_parquet(workdir / "estimate" / "estimates.parquet")
    steps = read_steps(run_dir, ["t_s", "truck_id", "smoothed.slope_rad"])
    steps = steps[steps["truck_id"].astype(str) == truck]
    assert len(estimates) == len(steps) > 100
    np.testing.assert_allclose(estimates["smoothed.slope_deg"], np.degrees(steps["smoothed.slope_rad"]),
                               rtol=1e-9, atol=1e-9)


def test_compare_ranks_the_users_estimator_with_the_built_ins(run_dir, workdir, capsys):
    out = workdir / "compare"
    assert main(["compare", str(run_dir), "--estimators", "smoothed", "ckf_kinematic_tuned", "--quantity", "slope",
                 "--out", str(out)]) == 0
    table = pd.read_csv(out / "comparison.csv")
    assert set(table["estimator"]) == {"smoothed", "ckf_kinematic_tuned"} and table["n_trucks"].eq(2).all()


def test_the_kinds_listing_shows_the_users_estimator_of_the_file(workdir, capsys):
    assert main(["estimators", "experiment.toml"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "ffrls  (mass; built-in; presets: paper)"
    assert f"{PLUGIN}  (slope; import path; presets: none)" in lines
    assert lines[lines.index(f"{PLUGIN}  (slope; import path; presets: none)") + 1] == "    time_constant_s = 2.0"
    assert "imm_ckf  (slope; built-in; presets: paper, tuned)" in lines


@pytest.mark.parametrize("kind,message", [
    ("user_plugin.smoothd:SmoothedSlope", "kind 'user_plugin.smoothd:SmoothedSlope': module 'user_plugin.smoothd' "
                                          "does not import (ModuleNotFoundError: No module named 'user_plugin.smoothd')"),
    ("user_plugin.smoothed:GRAVITY", "kind 'user_plugin.smoothed:GRAVITY': 9.80665 is not an estimator class "
                                     "(a subclass of estimators.base.Estimator)"),
    ("raising_cli_kind", "kind 'raising_cli_kind': entry point user_plugin.raising:Filter (raising-cli) of group "
                         "'massgrade.estimators' raised ZeroDivisionError: division by zero"),
])
def test_a_kind_that_does_not_load_is_one_line_naming_file_table_and_cause(workdir, installed_distribution,
                                                                          tmp_path, capsys, kind, message):
    if kind == "raising_cli_kind":
        (workdir / "user_plugin" / "raising.py").write_text("1 / 0\n")
        installed_distribution(tmp_path, "raising-cli", {kind: "user_plugin.raising:Filter"})
    path = tmp_path / "bad.toml"
    path.write_text(EXPERIMENT.replace(f'kind = "{PLUGIN}"', f'kind = "{kind}"'))
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == EXIT_BAD_INPUT
    assert capsys.readouterr().err == f"massgrade: error: {path}: [[estimators]] #3 ('smoothed'): {message}\n"
    assert not (tmp_path / "run").exists()
    assert main(["estimators", str(path)]) == EXIT_BAD_INPUT
    listing = capsys.readouterr()
    where = "" if kind == "raising_cli_kind" else f"{path}: [[estimators]] #3 ('smoothed'): "
    assert listing.err == f"massgrade: error: {where}{message}\n"
    assert "imm_ckf  (slope; built-in; presets: paper, tuned)" in listing.out.splitlines()
