"""massgrade budget: re-synthesized sensors equal the recording, the all / none rows equal real runs, the torque
gain enters a regression's mass in closed form, a plugin works, bad input is one line."""

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.report.budget import BUDGET_CSV, BUDGET_MD, figure_name
from analysis.rundir import (
    chunk_paths, fault_column, load_summary, read_experiment, read_trucks, sensor_column, time_order,
)
from estimators.features import FrameFeatures
from estimators.frame import Frame, VehicleParams
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.execute.budget import budget_cases, error_budget, fleet_scores, known_sources, select_variants
from runner.execute.replay import run_stepper, trip_codes
from runner.execute.resynthesis import recorded_setup, synthesize_chunks
from runner.logs.frames import LogError
from runner.truck.sensor_config import ERROR_GROUPS, NOT_ERRORS, SensorConfig, error_source_fields, with_errors
from runner.truck.sensors import SensorSuite
from sumo_net.fleet import read_fleet

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

PLUGIN = "budget_plugin.smoothed:SmoothedSlope"


def _experiment(name: str, sensors: str, faults: bool) -> str:
    return f"""
name = "{name}"
seed = 3
{'faults = "paper"' if faults else ''}
[run]
duration_s = 90.0
rows_per_chunk = 300
report = false
[fleet]
n_trucks = 5
[sensors]
preset = "{sensors}"
[scoring]
warmup_s = 10.0
converged_window_s = 10.0
[[estimators]]
name = "rls"
kind = "ffrls"
params = {{ forgetting = 1.0 }}
[[estimators]]
name = "mffrls_offset"
kind = "mffrls_offset"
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
    """The user's directory with the plugin package; the tests run in it."""
    directory = tmp_path_factory.mktemp("budget")
    plugin_package(directory, "budget_plugin")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(directory)
        yield directory


@pytest.fixture(scope="module")
def runs(workdir):
    """The same tiny run with the standard sensors and the paper's faults, and with perfect sensors, no faults."""
    out = {}
    for name, sensors, faults in (("standard", "standard", True), ("perfect", "perfect", False)):
        (workdir / f"{name}.toml").write_text(_experiment(name, sensors, faults))
        assert main(["run", f"{name}.toml", "--out", name, "--quiet"]) == 0
        out[name] = workdir / name
    return out


@pytest.fixture(scope="module")
def budget(runs):
    """The budget of the standard run for the torque gain and the faults."""
    return error_budget(runs["standard"], sources=["torque.gain", "faults"], workers=2, progress=False)


def _rows(table: pd.DataFrame, source: str) -> pd.Series:
    rows = table[table["source"] == source]
    return rows.set_index(["estimator", "quantity"])["rmse_only"]


def test_every_error_field_is_in_exactly_one_source():
    members = [f for group in ERROR_GROUPS.values() for fields_ in group.values() for f in fields_]
    errors = [f.name for f in dataclasses.fields(SensorConfig) if f.name not in NOT_ERRORS]
    assert errors and sorted(members) == sorted(errors)
    assert with_errors(SensorConfig(), set()) == SensorConfig.perfect()
    assert with_errors(SensorConfig(), set(members)) == SensorConfig()


def test_resynthesized_frames_equal_the_recording(runs):
    compared = 0
    for path, chunk in zip(chunk_paths(runs["standard"]), synthesize_chunks(runs["standard"]), strict=True):
        recorded = pq.read_table(path)  # laid out by truck; the synthesis runs in recorded (time) order
        recorded = recorded.take(pa.array(time_order(recorded["t_s"].to_numpy(), recorded["slot"].to_numpy())))
        for name, values in chunk.signals.items():
            column = sensor_column(name)
            if column in recorded.column_names:
                assert np.array_equal(recorded[column].to_numpy(), values, equal_nan=True), (path.name, name)
                compared += 1
    assert compared > 10


def test_a_fault_kind_alone_injects_the_runs_own_events_of_that_kind(runs):
    run_dir = runs["standard"]
    setup = recorded_setup(run_dir)
    kinds = sorted({spec.kind for spec in setup.faults})
    assert kinds == ["burst", "outlier"]
    known = known_sources(setup)
    assert {f"faults.{kind}" for kind in kinds} <= set(known) and "faults.stuck" not in known
    cases = {(c.source, c.mode): c.setup for c in budget_cases(setup, [f"faults.{kind}" for kind in kinds])}
    none = list(synthesize_chunks(run_dir, cases[("none", "none")]))
    recorded = [pq.read_table(path) for path in chunk_paths(run_dir)]
    recorded = [t.take(pa.array(time_order(t["t_s"].to_numpy(), t["slot"].to_numpy()))) for t in recorded]
    compared = 0
    for kind in kinds:
        only = synthesize_chunks(run_dir, cases[(f"faults.{kind}", "only")])
        for table, base, chunk in zip(recorded, none, only, strict=True):
            for signal in {spec.signal for spec in setup.faults}:
                flags = [table[fault_column(s.label)].to_numpy() for s in setup.faults
                         if s.kind == kind and s.signal == signal]
                expected = np.logical_or.reduce(flags) if flags else np.zeros(len(table), dtype=bool)
                changed = ~np.isclose(chunk.signals[signal], base.signals[signal], rtol=0, atol=0, equal_nan=True)
                assert np.array_equal(changed, expected), (kind, signal)
                compared += int(expected.sum())
    assert compared > 10


def test_all_row_equals_the_summary_and_none_row_a_perfect_run(runs, budget):
    assert budget.summary_check
    own = fleet_scores(load_summary(runs["standard"]))
    perfect = fleet_scores(load_summary(runs["perfect"]))
    all_rows, none_rows = _rows(budget.table, "all"), _rows(budget.table, "none")
    assert len(all_rows) == len(own) == 4  # three built-in variants and the plugin
    for key in own.index:
        assert all_rows[key] == own[key]
        assert none_rows[key] == perfect[key]
    assert (none_rows < all_rows).all()


def test_table_columns_floors_and_files(runs, budget, tmp_path):
    table = budget.table
    assert list(table.columns) == ["estimator", "quantity", "source", "rmse_all", "rmse_without", "rmse_only",
                                   "unit", "floor_rmse", "efficiency"]
    assert set(table["source"]) == {"all", "none", "torque.gain", "faults"}
    mass = table[table["quantity"] == "mass"]
    assert (mass["floor_rmse"] > 0).all() and np.isfinite(mass["efficiency"]).all()
    slope = table[(table["quantity"] == "slope") & (table["estimator"] == "ckf_kinematic_tuned")]
    assert (slope["floor_rmse"] > 0).all()
    assert main(["budget", str(runs["standard"]), "--source", "faults", "--estimator", "rls", "--out",
                 str(tmp_path / "b"), "--quiet", "--workers", "1"]) == 0
    written = pd.read_csv(tmp_path / "b" / BUDGET_CSV)
    assert set(written["estimator"]) == {"rls"} and set(written["source"]) == {"all", "none", "faults"}
    assert (tmp_path / "b" / figure_name("mass")).stat().st_size > 1000
    assert "rls" in (tmp_path / "b" / BUDGET_MD).read_text()


def _final_mass_and_gain_term(run_dir: Path, setup) -> pd.DataFrame:
    """Per trip: the final mass of ``rls`` and k = Σφ·F_t / Σφ² over the samples it used (the frames of ``setup``)."""
    meta, trucks = read_experiment(run_dir), read_trucks(run_dir)
    variants, _ = select_variants(meta, ["rls"])
    stepper, code_of = run_stepper(meta, trucks, variants)
    rows = []
    for chunk in synthesize_chunks(run_dir, setup):
        codes = trip_codes(chunk.table, code_of)
        est = stepper.step_rows(chunk.table["t_s"].to_numpy(), meta["run"]["step_s"],
                                chunk.table["slot"].to_numpy(), codes, chunk.signals)
        vehicle = VehicleParams.empty(len(codes))
        for code in np.unique(codes):
            vehicle.assign(codes == code, **stepper.vehicles[int(code)])
        frame = Frame.empty(len(codes), 0.1)
        frame.active[:] = True
        for name in ("engine_torque_Nm", "gear_ratio", "wheel_speed_mps", "accel_long_mps2"):
            getattr(frame, name)[:] = chunk.signals[name]
        features = FrameFeatures(frame, vehicle)
        rows.append(pd.DataFrame({"code": codes, "mass": est["rls.mass_kg"], "used": est["rls.updated"],
                                  "phi": features.excitation_mps2, "force": features.traction_force_N}))
    steps = pd.concat(rows, ignore_index=True)
    used = steps[steps["used"]]
    k = (used["phi"] * used["force"]).groupby(used["code"]).sum() / (used["phi"] ** 2).groupby(used["code"]).sum()
    return pd.DataFrame({"final": steps.groupby("code")["mass"].last(), "k": k})


def test_torque_gain_enters_a_regression_mass_in_closed_form(runs):
    """With only the gain g on, T' = (1 + g) T, so least squares y = m φ moves by Δm = g·Σφ F_t / Σφ²."""
    run_dir = runs["standard"]
    setup = recorded_setup(run_dir)
    gain = dataclasses.replace(setup, sensors=with_errors(setup.sensors, set(error_source_fields("torque.gain"))),
                               faults=())
    none = dataclasses.replace(setup, sensors=with_errors(setup.sensors, set()), faults=())
    with_gain, without = _final_mass_and_gain_term(run_dir, gain), _final_mass_and_gain_term(run_dir, none)
    trucks = read_trucks(run_dir)
    fleet = read_fleet(next((run_dir / "scenario").glob("*.rou.xml")))
    suite = SensorSuite(len(trucks), gain.sensors, setup.seed)
    entries = [fleet[v] for v in trucks["vehicle_id"]]
    suite.assign(np.arange(len(entries)), [e.truck_id for e in entries], [e.truck for e in entries],
                 [e.trip for e in entries])
    drawn = pd.Series(suite.torque_gain_bias_, index=range(len(entries)))
    expected = drawn * with_gain["k"]
    moved = with_gain["final"] - without["final"]
    assert len(moved) == len(trucks) and (drawn.abs() > 0.005).sum() >= 3
    np.testing.assert_allclose(moved.to_numpy(), expected.to_numpy(), rtol=0.1, atol=0.002 * 20000)
    relative = moved / trucks["mass_true_kg"].to_numpy()
    assert np.corrcoef(relative, drawn)[0, 1] > 0.9


def test_budget_cli_and_bad_input(runs, tmp_path, capsys):
    assert main(["budget", str(runs["standard"]), "--source", "torque.bogus"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "torque.bogus" in err and "torque.gain" in err and "faults" in err
    assert main(["budget", str(runs["standard"]), "--estimator", "nope"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "'nope'" in err and "mffrls_offset" in err and "smoothed" in err
    empty = tmp_path / "empty"
    shutil.copytree(runs["standard"], empty, ignore=shutil.ignore_patterns("steps", "summary.parquet"))
    assert main(["budget", str(empty)]) == EXIT_BAD_INPUT
    assert "has no results" in capsys.readouterr().err
    decimated = tmp_path / "decimated"
    shutil.copytree(runs["standard"], decimated)
    meta = json.loads((decimated / "experiment.json").read_text())
    meta["run"]["record_every"] = 2
    (decimated / "experiment.json").write_text(json.dumps(meta))
    with pytest.raises(LogError, match="record_every = 2"):
        next(synthesize_chunks(decimated))
    lacking = tmp_path / "lacking"
    shutil.copytree(runs["standard"], lacking)
    for path in chunk_paths(lacking):
        table = pq.read_table(path)
        pq.write_table(table.drop_columns(["true.accel_mps2"]), path)
    with pytest.raises(LogError, match=r"true\.accel_mps2"):
        next(synthesize_chunks(lacking))


def test_run_with_budget_true_writes_it_and_the_report_section(workdir):
    text = _experiment("with_budget", "can_only", False).replace("report = false", "report = true\nbudget = true")
    text = text.replace("n_trucks = 5", "n_trucks = 2").replace("duration_s = 90.0", "duration_s = 40.0")
    (workdir / "with_budget.toml").write_text(text)
    assert main(["run", "with_budget.toml", "--out", "with_budget", "--quiet"]) == 0
    table = pd.read_csv(workdir / "with_budget" / "budget" / BUDGET_CSV)
    assert set(table["source"]) == {"all", "none", "torque", "engine_speed", "wheel"}  # can_only: no IMU, no faults
    assert set(table["estimator"]) == {"smoothed"}  # the others need the accelerometer: NaN, nothing to budget
    report = (workdir / "with_budget" / "report.md").read_text()
    assert "## Error budget" in report and "budget/budget_slope.png" in report
