"""massgrade estimate on one vehicle's log: a bench truck's exported log gives the run's estimates;
irregular time, gaps, no accelerometer, traction force, altitude; every bad input named."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.rundir import load_summary, parse_column, read_steps
from estimators.bank import VariantSpec, default_variants, preset_variants
from estimators.base import GRAVITY
from runner.cli.main import EXIT_BAD_INPUT, main
from runner.experiment.schema import parse_experiment
from runner.logs.export import export_truck, truck_log
from runner.logs.frames import LogError
from runner.execute.run import run_experiment
from runner.logs.user_log import estimate_vehicle_log
from runner.logs.vehicle_log import slope_from_altitude
from runner.logs.vehicle_file import VEHICLE_KEYS, read_vehicle_file

MASS_KG, GRADE_RAD = 9000.0, 0.03
VARIANTS = [VariantSpec("mffrls", "mffrls"), *preset_variants("tuned")]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A tiny real run with the default variants (those ``massgrade estimate`` runs by default)."""
    doc = {"name": "userlog", "seed": 11, "run": {"duration_s": 80.0}, "fleet": {"n_trucks": 2}, "faults": "paper",
           "scoring": {"warmup_s": 20.0}}
    out = tmp_path_factory.mktemp("userlog") / "run"
    run_experiment(parse_experiment(doc, "userlog.toml", Path.cwd()), out, progress=False)
    return out


@pytest.fixture(scope="module")
def exported(run_dir, tmp_path_factory):
    """truck_001 of the run as a log (CSV) and a vehicle file."""
    return export_truck(run_dir, "truck_001", tmp_path_factory.mktemp("export"))


def _estimate(log: pd.DataFrame, vehicle: Path, tmp_path: Path, variants=None, name="log.csv", **kwargs):
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / name
    log.to_csv(path, index=False) if name.endswith(".csv") else log.to_parquet(path)
    return estimate_vehicle_log(path, vehicle, variants, tmp_path / "out", **kwargs)


@pytest.mark.sumo
def test_a_bench_trucks_uniform_complete_log_gives_the_runs_estimates_and_scores(run_dir, exported, tmp_path, capsys):
    log_path, vehicle_path = exported
    out = tmp_path / "out"
    assert main(["estimate", str(log_path), "--vehicle", str(vehicle_path), "--out", str(out), "--warmup-s", "20"]) == 0
    printed = capsys.readouterr().out
    estimates = pd.read_parquet(out / "estimates.parquet")
    steps = read_steps(run_dir)
    steps = steps[steps["truck_id"].astype(str) == "truck_001"]
    np.testing.assert_array_equal(estimates["time_s"], steps["t_s"])
    for spec in default_variants():
        for output, suffix, scale in (("mass_kg", "mass_kg", 1.0), ("slope_rad", "slope_deg", np.degrees(1.0))):
            if f"{spec.name}.{output}" in steps.columns:
                np.testing.assert_allclose(estimates[f"{spec.name}.{suffix}"], steps[f"{spec.name}.{output}"] * scale,
                                           rtol=1e-9, atol=1e-9)
    recorded = {c.replace(".slope_rad", ".slope_deg") for c in steps.columns
                if parse_column(c).kind == "estimate" and parse_column(c).name in ("mass_kg", "slope_rad")}
    assert set(estimates.columns) == {"time_s"} | recorded
    scores = pd.read_csv(out / "scores.csv")
    assert list(scores.columns) == ["estimator", "quantity", "rmse", "bias", "unit"]
    summary = load_summary(run_dir).query("truck_id == 'truck_001'")
    merged = scores.merge(summary, on=["estimator", "quantity"], suffixes=("", "_run"))
    assert len(merged) == len(scores) == len(summary)
    np.testing.assert_allclose(merged["rmse"], merged["rmse_run"], rtol=1e-7)
    np.testing.assert_allclose(merged["bias"], merged["bias_run"], rtol=1e-6, atol=1e-9)
    assert (merged["unit"] == merged["unit_run"]).all()
    assert "scores (after the warm-up)" in printed and "imm_ckf" in printed and "estimates.parquet" in printed


@pytest.mark.sumo
def test_traction_force_instead_of_torque_gives_the_same_estimates(run_dir, exported, tmp_path):
    log_path, vehicle_path = exported
    log = pd.read_csv(log_path)
    vehicle = read_vehicle_file(vehicle_path).values
    force = log["engine_torque_nm"] * log["gear_ratio"] * vehicle["final_drive"] * vehicle["driveline_efficiency"] \
        / vehicle["wheel_radius_m"]
    with_force = log.drop(columns=["engine_torque_nm", "gear_ratio"]).assign(traction_force_n=force)
    # the joint EKFs and shift_mass use the gear-dependent rotating inertia (shift_mass also the gear-imposed engine
    # speed of its clutch check), which a log of the force alone does not give
    joint = [c for c in _estimate(log, vehicle_path, tmp_path / "t").estimates.columns
             if c.startswith(("joint_ekf", "shift_mass"))]
    assert joint
    by_torque = _estimate(log, vehicle_path, tmp_path / "t").estimates.drop(columns=joint)
    by_force = _estimate(with_force, vehicle_path, tmp_path / "f", name="log.parquet").estimates.drop(columns=joint)
    assert by_force.isna().sum().equals(by_torque.isna().sum())
    pd.testing.assert_frame_equal(by_force, by_torque, rtol=1e-9, atol=1e-9)


def _synthetic(times: np.ndarray, vehicle: dict) -> pd.DataFrame:
    """A truck accelerating at 0.5 m/s² from 4 m/s up a constant 3 % slope (angle), perfect sensors, traction at
    the wheels."""
    speed = 4.0 + 0.5 * times
    accel = 0.5 + GRAVITY * np.sin(GRADE_RAD)  # accelerometer: v̇ + g·sin β
    drag = 0.5 * vehicle["air_density_kgpm3"] * vehicle["drag_area_m2"] * speed**2
    force = MASS_KG * (accel + vehicle["rolling_resistance"] * GRAVITY) + drag  # y = F − drag = m·(a_sen + f·g)
    s = 4.0 * times + 0.25 * times**2
    return pd.DataFrame({"time_s": times, "speed_mps": speed, "accel_mps2": accel, "traction_force_n": force,
                         "mass_ref_kg": MASS_KG, "altitude_m": 300.0 + s * np.sin(GRADE_RAD)})


@pytest.fixture
def vehicle_toml(tmp_path) -> Path:
    path = tmp_path / "vehicle.toml"
    path.write_text("")  # every key at its default
    return path


def test_irregular_time_uses_each_samples_own_interval(vehicle_toml, tmp_path):
    rng = np.random.default_rng(4)
    times = np.round(np.cumsum(rng.uniform(0.05, 0.15, 600)), 6)  # irregular, µs time stamps
    log = _synthetic(times, read_vehicle_file(vehicle_toml).values)
    result = _estimate(log, vehicle_toml, tmp_path, VARIANTS, warmup_s=30.0)
    scores = result.scores.set_index(["estimator", "quantity"])
    assert scores.loc[("ckf_kinematic_tuned", "slope"), "rmse"] < 0.02  # deg; a uniform Δt would be off by ~1°
    assert abs(result.estimates["mffrls.mass_kg"].iloc[-1] - MASS_KG) < 1e-3 * MASS_KG
    # the slope reference from altitude: asin(Δh/Δs) of a constant slope is that slope
    np.testing.assert_allclose(slope_from_altitude(times, log["speed_mps"].to_numpy(), log["altitude_m"].to_numpy(),
                                                   50.0)[100:-100], np.degrees(GRADE_RAD), atol=2e-3)
    assert result.log.slope_reference == "altitude_m" and result.log.traction_given


def test_without_accelerometer_nothing_is_fabricated_and_the_report_says_what_is_supported(vehicle_toml, tmp_path):
    rng = np.random.default_rng(5)
    times = np.round(np.cumsum(rng.uniform(0.05, 0.15, 300)), 6)
    log = _synthetic(times, read_vehicle_file(vehicle_toml).values).drop(columns=["accel_mps2"])
    variants = [*VARIANTS, VariantSpec("rls_mf", "rls_mf"), VariantSpec("joint_ekf", "joint_ekf")]
    result = _estimate(log, vehicle_toml, tmp_path, variants)
    assert not result.log.accel_given and np.isnan(result.log.signals["accel_long_mps2"]).all()
    est = result.estimates
    # the regressions on the accelerometer and the slope filters have no support: NaN, not their prior
    assert est["mffrls.mass_kg"].isna().all() and est["ckf_kinematic_tuned.slope_deg"].isna().all()
    assert est["imm_ckf_tuned.slope_deg"].isna().all()
    # the signals support the torque balance with the wheel speed, but a constant acceleration up a constant
    # slope does not tell mass from slope: the joint EKF reports NaN (its posterior never narrows)
    assert est["joint_ekf.mass_kg"].isna().all() and est["joint_ekf.slope_deg"].isna().all()
    assert np.isfinite(est["rls_mf.mass_kg"]).all()      # rls_mf has no such test: its numbers stand
    report = result.report()
    assert "acceleration none (no accel_mps2)" in report
    assert "  mffrls: no mass (needs accel_long_mps2: NaN)" in report
    assert "  joint_ekf: mass, slope" in report and "  rls_mf: mass, slope" in report
    assert "  ckf_kinematic_tuned: no slope (needs accel_long_mps2: NaN)" in report


@pytest.mark.sumo
def test_a_gap_holds_the_estimators_instead_of_differentiating_across_it(exported, tmp_path):
    log_path, vehicle_path = exported
    log = pd.read_csv(log_path)
    gap = (log["time_s"] > 30.0) & (log["time_s"] < 45.0)
    with_gap = log[~gap].reset_index(drop=True)
    after = int(np.flatnonzero(with_gap["time_s"] >= 45.0)[0])
    held = _estimate(with_gap, vehicle_path, tmp_path / "g").estimates
    # (rls_mf and the joint EKFs do not difference the wheel speed; the joint EKFs predict across the gap's Δt)
    slopes = [c for c in held.columns if c.endswith(".slope_deg") and not c.startswith(("rls_mf", "joint_ekf"))]
    # no wheel-speed difference at the first row after the gap: every slope filter holds there ...
    pd.testing.assert_series_equal(held[slopes].iloc[after], held[slopes].iloc[after - 1], check_names=False)
    # ... and updates again within the next rows (the paper's gate rejects about half of the steps)
    assert (held[slopes].iloc[after + 1:after + 11] != held[slopes].iloc[after]).to_numpy().any()
    across = _estimate(with_gap, vehicle_path, tmp_path / "a", max_gap_s=100.0).estimates  # gap not recognised
    assert (across[slopes].iloc[after] != across[slopes].iloc[after - 1]).any()
    # the gap is one missing sample: the same as an explicit empty row in it
    empty = pd.DataFrame({"time_s": [37.5]}).reindex(columns=log.columns)
    empty[["brake", "shifting"]] = 0
    explicit = pd.concat([with_gap.iloc[:after], empty, with_gap.iloc[after:]], ignore_index=True)
    by_row = _estimate(explicit, vehicle_path, tmp_path / "e", max_gap_s=100.0).estimates
    # (the joint EKFs predict over the first row's Δt after a missing sample: 15 s across the gap, 7.5 s after the
    # explicit row, so they are compared only where they hold)
    joint = [c for c in held.columns if c.startswith("joint_ekf")]
    pd.testing.assert_frame_equal(by_row.drop(index=after).reset_index(drop=True).drop(columns=joint),
                                  held.drop(columns=joint))
    np.testing.assert_array_equal(by_row[joint].iloc[:after], held[joint].iloc[:after])


@pytest.mark.sumo
def test_slope_reference_from_the_trucks_altitude(run_dir, exported, tmp_path):
    log_path, vehicle_path = exported
    log = pd.read_csv(log_path)
    result = _estimate(log.drop(columns=["slope_ref_deg"]), vehicle_path, tmp_path)
    derived = result.log.slope_ref_deg
    ok = np.isfinite(derived)
    assert ok.mean() > 0.8
    error = derived[ok] - log["slope_ref_deg"].to_numpy()[ok]
    assert np.sqrt(np.mean(error**2)) < 0.15  # deg: z of the truck's front against SUMO's back-to-front chord


def test_initial_mass_from_the_vehicle_file_is_the_starting_guess(vehicle_toml, tmp_path):
    times = np.round(np.arange(1, 101) * 0.1, 6)
    log = _synthetic(times, read_vehicle_file(vehicle_toml).values).assign(speed_mps=1.0)  # below every min speed
    vehicle_toml.write_text("initial_mass_kg = 12345.0\n")
    estimates = _estimate(log, vehicle_toml, tmp_path).estimates
    assert (estimates["mffrls.mass_kg"] == 12345.0).all()
    np.testing.assert_allclose(estimates["rls_mf.mass_kg"], 12345.0, rtol=1e-12)  # rls_mf holds 1/m


@pytest.mark.sumo
@pytest.mark.parametrize("change, message", [
    (lambda log: log.iloc[:0], r"the log has no rows"),
    (lambda log: log.drop(columns=["time_s"]), r"missing column\(s\) \['time_s'\]"),
    (lambda log: log.drop(columns=["speed_mps"]), r"missing column\(s\) \['speed_mps'\]"),
    (lambda log: log.drop(columns=["engine_torque_nm", "gear_ratio"]), r"found neither"),
    (lambda log: log.assign(traction_force_n=1.0), r"not both"),
    (lambda log: log.drop(columns=["gear_ratio"]), r"engine_torque_nm needs the column gear_ratio"),
    (lambda log: log.assign(speed_mps=log["speed_mps"] * 3.6), r"'speed_mps'.*look like km/h"),
    (lambda log: log.assign(accel_mps2=log["accel_mps2"] * 9.81 * 10), r"'accel_mps2'.*above 15 m/s²"),
    (lambda log: log.assign(yaw_rate_radps=np.r_[np.full(len(log) // 2, 5.0), np.full(len(log) - len(log) // 2, -5.0)]),
     r"'yaw_rate_radps'.*looks like deg/s"),
    (lambda log: log.assign(steer_angle_rad=np.full(len(log), 30.0)), r"'steer_angle_rad'.*looks like degrees"),
    (lambda log: log.assign(engine_torque_nm=-log["engine_torque_nm"].abs() - 500), r"looks like a flipped sign"),
    (lambda log: log.assign(mass_ref_kg=log["mass_ref_kg"] / 1000), r"looks like tonnes"),
    (lambda log: log.iloc[[0, 2, 1, 3, 4]], r"'time_s' is not strictly increasing at row 2 \(\d+\.\d+ after"),
    (lambda log: log.assign(time_s=np.r_[log["time_s"].iloc[:3], np.nan, log["time_s"].iloc[4:]]), r"'time_s' row 3"),
    (lambda log: log.assign(speed_mps=["12x", *log["speed_mps"].iloc[1:]]),
     r"'speed_mps' row 0: '12x' is not a number"),
    (lambda log: log.assign(brake=[7, *log["brake"].iloc[1:]]), r"'brake' row 0: 7 is not 0/1"),
    (lambda log: log.iloc[:1], r"single row"),
])
def test_bad_logs_are_refused_naming_file_column_and_value(exported, tmp_path, change, message):
    log_path, vehicle_path = exported
    bad = change(pd.read_csv(log_path))
    bad.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(LogError, match=r"bad\.csv: .*" + message):
        estimate_vehicle_log(tmp_path / "bad.csv", vehicle_path, None, tmp_path / "out")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("text, message", [
    ("mass_kg = 3.0", r"unknown key 'mass_kg' \(= 3.0; allowed: final_drive, "),
    ('wheel_radius_m = "0.5"', r"wheel_radius_m = '0.5' must be a number"),
    ("driveline_efficiency = 1.5", r"driveline_efficiency = 1.5 is out of range \(0, 1\]"),
    ("rolling_resistance = -0.1", r"rolling_resistance = -0.1 is out of range \[0, 0.05\]"),
    ("cog_to_front_axle_m = 5.0", r"cog_to_front_axle_m = 5.0 must be less than wheelbase_m = 4.2"),
    ("final_drive = ", r"not valid TOML"),
])
def test_bad_vehicle_files_are_refused_naming_key_and_value(tmp_path, text, message):
    path = tmp_path / "veh.toml"
    path.write_text(text + "\n")
    with pytest.raises(LogError, match=r"veh\.toml: " + message):
        read_vehicle_file(path)


def test_vehicle_file_defaults_are_the_rigid_truck_and_documented(tmp_path):
    from sumo_net.trucks import RIGID_6T

    path = tmp_path / "veh.toml"
    path.write_text("")
    values = read_vehicle_file(path).values
    assert values["final_drive"] == RIGID_6T.final_drive and values["wheelbase_m"] == RIGID_6T.wheelbase_m
    assert values["initial_mass_kg"] is None
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = readme[readme.index("## Log format"):readme.index("## From Python")]
    for key in VEHICLE_KEYS:
        assert f"`{key}`" in section, key


@pytest.mark.sumo
def test_cli_errors_exit_2_with_the_message(exported, tmp_path, capsys):
    log_path, vehicle_path = exported
    bad_vehicle = tmp_path / "veh.toml"
    bad_vehicle.write_text("initial_mass_kg = 1000.0\n")  # below mffrls's mass bounds
    args = ["--out", str(tmp_path / "o")]
    assert main(["estimate", str(log_path), "--vehicle", str(bad_vehicle), *args]) == EXIT_BAD_INPUT
    assert "initial_mass_kg = 1000.0 does not suit estimator 'ffrls'" in capsys.readouterr().err
    absent = tmp_path / "absent.csv"
    assert main(["estimate", str(absent), "--vehicle", str(vehicle_path), *args]) == EXIT_BAD_INPUT
    assert str(absent) in capsys.readouterr().err


@pytest.mark.sumo
def test_truck_log_names_the_run_trucks_on_a_typo(run_dir):
    with pytest.raises(LogError, match=r"no truck 'truck_9' \(the run has: truck_000, truck_001\)"):
        truck_log(run_dir, "truck_9")


@pytest.mark.sumo
def test_a_log_without_references_leaves_no_earlier_logs_scores_in_the_out_dir(exported, tmp_path):
    log_path, vehicle_path = exported
    log = pd.read_csv(log_path)
    scored = _estimate(log, vehicle_path, tmp_path, VARIANTS, warmup_s=0.0)
    assert scored.scores is not None and (tmp_path / "out" / "scores.csv").is_file()
    unscored = _estimate(log.drop(columns=["mass_ref_kg", "slope_ref_deg", "altitude_m"]), vehicle_path, tmp_path,
                         VARIANTS, warmup_s=0.0)
    assert unscored.scores is None and not (tmp_path / "out" / "scores.csv").exists()
    assert "scores.csv" not in unscored.report()
