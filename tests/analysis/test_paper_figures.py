"""Figures like the paper's (runner.paper.figures) and the measurements of the replication report
(runner.paper.diagnostics), on the shared tiny real run and on closed forms."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from runner.paper.diagnostics import huber_residuals, mass_diagnostics, slope_diagnostics
from runner.paper.figures import (ELAPSED, flag_windows, mass_figure, mass_figure_data, mode_figure,
                                    mode_figure_data, slope_figure, slope_figure_data, truck_trace,
                                    truck_with_load)
from analysis.rundir import chunk_paths, read_experiment, read_trucks
from estimators.registry import create
from estimators.presets import wheel_speed_measurement_noise
from runner.truck.sensor_config import SensorConfig

#: The paper's outliers, s after departure (the tiny run has faults = "paper" on every truck).
OUTLIER_TIMES_S = (28.0, 57.0)


def _raw_truck(run_dir, truck_id: str, columns: list[str]) -> pd.DataFrame:
    """The truck's steps read straight from the chunk files, not through analysis.rundir.read_steps."""
    frame = pd.concat([pq.read_table(path, columns=["t_s", "truck_id", *columns]).to_pandas()
                       for path in chunk_paths(run_dir)])
    return frame[frame["truck_id"].astype(str) == truck_id].sort_values("t_s").reset_index(drop=True)


def _truck_on(run_dir, route: str) -> str:
    trucks = read_trucks(run_dir)
    return str(trucks.loc[trucks["route"] == route, "truck_id"].iloc[0])


def test_flag_windows_are_runs_of_true_samples():
    t = np.arange(8) * 0.5
    flags = np.array([0, 1, 1, 0, 0, 1, 0, 1], bool)
    assert flag_windows(t, flags, 0.5) == [(0.5, 1.5), (2.5, 3.0), (3.5, 4.0)]
    assert flag_windows(t, np.zeros(8, bool), 0.5) == []
    assert flag_windows(t, np.ones(8, bool), 0.5) == [(0.0, 4.0)]


@pytest.mark.sumo
def test_trace_is_the_recorded_truck_in_time_since_departure(tiny_run):
    truck_id = _truck_on(tiny_run, "coupled")
    trace = truck_trace(tiny_run, truck_id, ["true.slope_rad"])
    raw = _raw_truck(tiny_run, truck_id, ["true.slope_rad"])
    np.testing.assert_array_equal(trace["true.slope_rad"].to_numpy(), raw["true.slope_rad"].to_numpy())
    np.testing.assert_allclose(trace[ELAPSED].to_numpy(), raw["t_s"].to_numpy() - raw["t_s"].min())
    with pytest.raises(ValueError, match="no steps of truck 'truck_999'"):
        truck_trace(tiny_run, "truck_999", ["true.slope_rad"])
    with pytest.raises(ValueError, match="step column.*nope.slope_rad not recorded"):
        truck_trace(tiny_run, truck_id, ["nope.slope_rad"])


@pytest.mark.sumo
def test_truck_with_load_names_the_loads(tiny_run):
    trucks = read_trucks(tiny_run)
    assert truck_with_load(tiny_run, float(trucks["load_kg"].iloc[2])) == trucks["truck_id"].iloc[2]
    with pytest.raises(ValueError, match=r"0 trucks with load_kg = -1.0 .*loads: \["):
        truck_with_load(tiny_run, -1.0)


@pytest.mark.sumo
def test_mass_figure_plots_the_recorded_truth_estimates_and_outliers(tiny_run, tmp_path):
    truck_id = _truck_on(tiny_run, "highway")
    data = mass_figure_data(tiny_run, truck_id, ["ffrls", "mffrls"])
    raw = _raw_truck(tiny_run, truck_id, ["true.mass_kg", "ffrls.mass_kg", "mffrls.mass_kg", "true.shifting"])
    np.testing.assert_allclose(data.truth, raw["true.mass_kg"].to_numpy() / 1000.0)
    np.testing.assert_allclose(data.series["mffrls.mass_kg"], raw["mffrls.mass_kg"].to_numpy() / 1000.0)
    # The outliers are the paper's, timed from departure (the first recorded step is at most one step later).
    assert data.outliers and all(min(abs(t - o) for o in OUTLIER_TIMES_S) <= 0.1 + 1e-9 for t in data.outliers)
    assert data.windows["warmup"][1] == [(0.0, read_experiment(tiny_run)["scoring"]["warmup_s"])]
    shifted = sum(b - a for a, b in data.windows["shift"][1])
    assert shifted == pytest.approx(0.1 * raw["true.shifting"].sum())
    path = mass_figure(tiny_run, truck_id, ["ffrls", "mffrls"], "test", tmp_path / "mass.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.sumo
def test_slope_figure_shades_straights_bursts_and_plots_degrees(tiny_run, tmp_path):
    truck_id = _truck_on(tiny_run, "coupled")
    data = slope_figure_data(tiny_run, truck_id, ["ckf_kinematic", "imm_ckf"])
    raw = _raw_truck(tiny_run, truck_id, ["true.slope_rad", "imm_ckf.slope_rad", "true.steering_angle_rad"])
    np.testing.assert_allclose(data.truth, np.degrees(raw["true.slope_rad"].to_numpy()))
    np.testing.assert_allclose(data.series["imm_ckf.slope_rad"], np.degrees(raw["imm_ckf.slope_rad"].to_numpy()))
    # The burst of the paper starts 32 s after departure and lasts 5 s (the run is 60 s long).
    (_text, bursts) = data.windows["burst"]
    assert len(bursts) == 1 and bursts[0][0] == pytest.approx(32.0, abs=0.11)
    assert bursts[0][1] - bursts[0][0] == pytest.approx(5.0, abs=0.11)
    # Straight stretches: the front wheels hardly steer there, and the coupled road also turns.
    text, straight = data.windows["straight"]
    assert text.startswith("straight") and straight
    inside = np.zeros(len(data.elapsed_s), bool)
    for a, b in straight:
        inside |= (data.elapsed_s >= a) & (data.elapsed_s < b - 1e-9)
    assert np.abs(data.extra["wheel_angle_deg"][inside]).max() < 0.5
    assert np.abs(data.extra["wheel_angle_deg"][~inside]).max() > 2.0
    path = slope_figure(tiny_run, truck_id, [("a", ["ckf_kinematic"]), ("b", ["imm_ckf"])], "test",
                        tmp_path / "slope.png")
    assert path.stat().st_size > 0


@pytest.mark.sumo
def test_mode_figure_plots_probabilities_that_sum_to_one(tiny_run, tmp_path):
    truck_id = _truck_on(tiny_run, "coupled")
    data = mode_figure_data(tiny_run, truck_id, ["imm_ckf"])
    total = data.series["imm_ckf.p_kinematic"] + data.series["imm_ckf.p_dynamic"]
    np.testing.assert_allclose(total[np.isfinite(total)], 1.0, atol=1e-9)
    raw = _raw_truck(tiny_run, truck_id, ["true.brake"])
    assert sum(b - a for a, b in data.windows["braking"][1]) == pytest.approx(0.1 * raw["true.brake"].sum())
    assert mode_figure(tiny_run, truck_id, ["imm_ckf"], "test", tmp_path / "modes.png").is_file()


@pytest.mark.sumo
def test_huber_residuals_reproduce_the_recorded_mffrls_update(tiny_run):
    """θ_k = clip(θ_{k−1} + L ψ r) with P_{k−1} from the recorded variance: the residuals are the filter's."""
    steps = huber_residuals(tiny_run, "mffrls", ("mffrls.mass_var_kg2",))
    est = create("mffrls")
    previous = steps.groupby("truck_id", observed=True)[["mffrls.mass_kg", "mffrls.mass_var_kg2"]].shift(1)
    used = steps["mffrls.updated"].to_numpy(bool) & previous["mffrls.mass_kg"].notna().to_numpy()
    assert used.sum() > 100
    P = previous["mffrls.mass_var_kg2"].to_numpy()[used] / est.residual_std**2
    phi, r, psi = (steps[c].to_numpy()[used] for c in ("phi_mps2", "residual_N", "huber_weight"))
    gain = P * phi / (est.forgetting + phi * phi * P)
    expected = np.clip(previous["mffrls.mass_kg"].to_numpy()[used] + gain * psi * r, *est.mass_bounds_kg)
    np.testing.assert_allclose(steps["mffrls.mass_kg"].to_numpy()[used], expected, rtol=1e-9)
    # The 1500 N·m torque outlier (with the 3 m/s² accelerometer one, which partly cancels it in
    # r = y − φ m̂) is beyond c = 200 N: ψ < 1 wherever it was used, ψ ≈ 0 mostly.
    outlier = steps["fault.outlier:engine_torque_Nm"].to_numpy(bool) & used
    weights = steps["huber_weight"].to_numpy()[outlier]
    assert outlier.sum() >= 3 and weights.max() < 1.0 and np.median(weights) < 0.1


@pytest.mark.sumo
def test_mass_diagnostics_per_truck(tiny_run):
    table = mass_diagnostics(tiny_run, ["ffrls", "mffrls"])
    trucks = read_trucks(tiny_run).set_index("truck_id")
    assert set(table.index) == set(trucks.index)
    assert (table["load_kg"] == trucks.loc[table.index, "load_kg"]).all()
    assert ((table["used_share"] >= 0) & (table["used_share"] <= 1)).all()
    assert ((table["mean_weight"] > 0) & (table["mean_weight"] <= 1)).all()
    assert {"ffrls.rmse_before_outlier_kg", "mffrls.first_within_5pct_s"} <= set(table.columns)


@pytest.mark.sumo
def test_slope_diagnostics_pool_conditions(tiny_run):
    table = slope_diagnostics(tiny_run, ["ckf_kinematic", "imm_ckf"])
    assert set(table["condition"]) == {"motion", "braking", "faults"}
    braking = table[table["condition"] == "braking"]
    faults = table[table["condition"] == "faults"]
    assert braking["n_samples"].sum() == faults["n_samples"].sum()
    straight = table[(table["condition"] == "motion") & table["bin"].str.startswith("straight")].iloc[0]
    turning = table[(table["condition"] == "motion") & table["bin"].str.startswith("turning")].iloc[0]
    # The kinematic model's error term v_y r_z vanishes on straights and not in turns.
    assert straight["kinematic_error_rms_deg"] < 0.01 < turning["kinematic_error_rms_deg"]
    assert 0.0 <= turning["imm_ckf.p_kinematic_mean"] <= 1.0
    # The differentiated wheel speed's error: white noise σ_v and resolution ρ give 2(σ_v² + ρ²/12)/Δt².
    clean = table[(table["condition"] == "faults") & (table["bin"] == "clean")].iloc[0]
    expected = wheel_speed_measurement_noise(SensorConfig().wheel_speed_noise_mps,
                                             SensorConfig().wheel_speed_resolution_mps, 0.1)[1]
    assert clean["speed_rate_noise_var_m2ps4"] == pytest.approx(expected, rel=0.15)
