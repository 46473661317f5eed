"""``massgrade paper``: the paper's cases as experiment files, their tabulation, one real run."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.rundir import SUMMARY_FILE, load_summary, read_steps, read_trucks, true_column
from runner.cli.main import main
from runner.experiment.schema import load_experiment
from runner.paper.cases import (PAPER_CASES, PAPER_FIGURES, PAPER_TABLE_3, PAPER_TABLE_5, SENSOR_SETTINGS,
                                experiment_name, experiment_paths, select_cases)
from runner.paper.run import run_paper
from runner.paper.tables import EXTRA_COLUMNS, LONG_COLUMNS, case_table, long_table, paper_tables, tables_markdown
from runner.paper.report import differences, report_markdown
from runner.truck.sensor_config import SensorConfig
from sumo_net.spec import NetworkSpec
from sumo_net.trucks import RIGID_6T

PAPER_LOADS = (0.0, 3000.0, 5000.0)
#: The issue's text, typed in: the paper's published RMSEs (Tables 3-5), per load 0 / 3000 / 5000 kg.
ISSUE_NUMBERS = {
    ("Table 3", "ffrls"): (269.72, 222.12, 259.16), ("Table 3", "mffrls"): (167.34, 175.37, 169.75),
    ("Table 4", "ffrls"): (269.72, 390.11, 406.57), ("Table 4", "mffrls"): (159.28, 311.78, 345.67),
    ("Table 5", "ckf_dynamic"): (0.331, 0.348, 0.309), ("Table 5", "ckf_kinematic"): (2.547, 2.387, 2.648),
    ("Table 5", "imm_ckf"): (0.328, 0.331, 0.301),
}
CASES = {c.case: c for c in PAPER_CASES}
#: Paper-parameter variants each kind of case must hold (their params are the registry defaults).
PAPER_VARIANTS = {"mass": {"ffrls", "mffrls"},
                  "slope": {"mffrls", "ckf_kinematic", "ckf_dynamic", "ekf_kinematic", "ekf_dynamic", "imm_ckf"}}


def _outliers_and_bursts(experiment):
    outliers = {f.signal: f for f in experiment.faults if f.kind == "outlier"}
    bursts = [f for f in experiment.faults if f.kind == "burst"]
    return outliers, bursts


@pytest.mark.parametrize("path", experiment_paths(), ids=lambda p: p.stem)
def test_experiment_files_hold_the_paper_conditions(path):
    experiment = load_experiment(path)
    case, sensors = next((c, s) for c in PAPER_CASES for s in SENSOR_SETTINGS if experiment_name(c.case, s) == path.stem)
    assert experiment.name == path.stem
    # The paper's truck (Table 1: 6000 kg, r_e 0.6 m, eta 0.92, rho 1.206, A*Cd = 7 * 0.8) and loads.
    assert experiment.fleet.class_shares == (("rigid_6t", 1.0),)
    assert (RIGID_6T.curb_mass_kg, RIGID_6T.wheel_radius_m, RIGID_6T.driveline_efficiency,
            RIGID_6T.air_density_kgpm3) == (6000.0, 0.6, 0.92, 1.206)
    assert RIGID_6T.drag_area_m2 == pytest.approx(7.0 * 0.8)
    assert experiment.fleet.load_mode == "kg" and experiment.fleet.load_values == PAPER_LOADS
    assert experiment.fleet.n_trucks == len(PAPER_LOADS)
    # The paper's outliers at 28 s and 57 s on torque and accelerometer, on every truck.
    outliers, bursts = _outliers_and_bursts(experiment)
    assert set(outliers) == {"engine_torque_Nm", "accel_long_mps2"}
    assert all(f.times_s == (28.0, 57.0) and f.share == 1.0 and not f.truck_ids for f in outliers.values())
    # Noise bursts 32-37 s and 90-95 s in the slope tests only (section 5.2.2).
    if case.quantity == "slope":
        assert [(b.signal, b.times_s, b.duration_s, b.share) for b in bursts] == [("accel_long_mps2", (32.0, 90.0), 5.0, 1.0)]
    else:
        assert bursts == []
    # Sensors: the defaults, or near-perfect (no bias, scale error, latency, resolution or pitch).
    if sensors == "realistic":
        assert experiment.sensors == SensorConfig()
    else:
        s = experiment.sensors
        assert (s.torque_gain_bias_std, s.torque_latency_s, s.torque_resolution_rel, s.wheel_scale_error_max,
                s.accel_bias_std_mps2, s.accel_misalignment_std_deg, s.chassis_pitch) == (0, 0, 0, 0, 0, 0, False)
        assert 0 < s.accel_noise_mps2 <= 0.01 and 0 < s.torque_noise_rel <= 0.005
    variants = {v.name: v for v in experiment.estimators}
    assert set(case.estimators) <= set(variants)
    for name in PAPER_VARIANTS[case.quantity]:
        assert variants[name].kind == name and variants[name].params == {}
    if case.quantity == "slope":
        assert all(variants[name].mass_source == "mffrls" for name in case.estimators)
    # Each truck drives about as long as the paper's runs, one after the other.
    driving_s = experiment.run.duration_s - experiment.fleet.depart_spacing_s * (len(PAPER_LOADS) - 1)
    assert 100.0 <= driving_s <= 160.0


def test_cases_run_on_the_paper_roads():
    routes = {load_experiment(p).name: dict(load_experiment(p).fleet.route_weights) for p in experiment_paths()}
    expected = {"mass_micro": "mass_micro", "mass_normal": "mass_normal", "slope_straight": "grade",
                "slope_coupled": "coupled"}
    for case, route in expected.items():
        for sensors in SENSOR_SETTINGS:
            assert routes[experiment_name(case, sensors)] == {route: 1.0}
    micro, normal = (load_experiment(experiment_paths(select_cases([c]))[0]) for c in ("mass_micro", "mass_normal"))
    assert micro.fleet.driver.accel_mps2 < normal.fleet.driver.accel_mps2
    spec = NetworkSpec.from_toml(experiment_paths()[0].parent / "roads_paper.toml")
    roads = {r.id: r for r in spec.roads}
    route_roads = {r.id: r.roads for r in spec.routes}
    # The mass roads are flat; the straight-grade road climbs and falls (section 5.2.2).
    assert all(set(roads[r].grades_pct) == {0.0} for r in route_roads["mass_micro"] + route_roads["mass_normal"])
    assert max(roads["grade"].grades_pct) >= 4.0 and min(roads["grade"].grades_pct) < 0.0
    coupled = load_experiment(experiment_paths(select_cases(["slope_coupled"]))[0])
    assert coupled.network_source == "default"


def test_unknown_case_is_named():
    with pytest.raises(ValueError, match="unknown paper case 'mass_fast'"):
        select_cases(["mass_fast"])


def _synthetic_summary(case: str, quantity: str, rmse: dict[tuple[str, float, str], float]) -> pd.DataFrame:
    rows = [{"run_id": f"{experiment_name(case, sensors)}-0123456789", "truck_id": f"truck_{i:03d}", "load_kg": load,
             "estimator": estimator, "quantity": quantity, "rmse": value}
            for i, ((sensors, load, estimator), value) in enumerate(rmse.items())]
    return pd.DataFrame(rows)


def test_mass_table_puts_bench_next_to_paper_with_ratios():
    rmse = {}
    for k, sensors in enumerate(SENSOR_SETTINGS):
        for j, load in enumerate(PAPER_LOADS):
            rmse[(sensors, load, "ffrls")] = 400.0 + 100 * j + k
            rmse[(sensors, load, "mffrls")] = 100.0 + 10 * j
    summary = _synthetic_summary("mass_micro", "mass", rmse)
    # Rows of another case or quantity must not leak in.
    other = _synthetic_summary("mass_normal", "mass", {("paperlike", 0.0, "ffrls"): 1.0})
    table = case_table(pd.concat([summary, other]), CASES["mass_micro"])
    assert list(table.index) == [(s, load) for s in SENSOR_SETTINGS for load in PAPER_LOADS]
    assert table.loc[("realistic", 3000.0), "ffrls"] == 501.0
    assert table.loc[("realistic", 3000.0), "mffrls/ffrls"] == pytest.approx(110.0 / 501.0)
    assert table.loc[("paperlike", 5000.0), "ffrls (paper)"] == PAPER_TABLE_3[5000.0]["ffrls"] == 259.16
    assert table.loc[("paperlike", 0.0), "mffrls/ffrls (paper)"] == pytest.approx(167.34 / 269.72)
    assert table["mffrls_offset"].isna().all()
    assert "mffrls_offset (paper)" not in table


def test_slope_table_ratios_of_imm_against_single_filters():
    rmse = {(s, load, e): v for s in SENSOR_SETTINGS for load in PAPER_LOADS
            for e, v in (("ckf_dynamic", 0.5), ("ckf_kinematic", 0.8), ("imm_ckf", 0.4))}
    table = case_table(_synthetic_summary("slope_coupled", "slope", rmse), CASES["slope_coupled"])
    assert table["imm_ckf/ckf_dynamic"].tolist() == pytest.approx([0.8] * 6)
    assert table["imm_ckf/ckf_kinematic"].tolist() == pytest.approx([0.5] * 6)
    assert table.loc[("paperlike", 3000.0), "imm_ckf/ckf_dynamic (paper)"] == pytest.approx(0.331 / 0.348)
    assert table.loc[("realistic", 5000.0), "ckf_kinematic (paper)"] == PAPER_TABLE_5[5000.0]["ckf_kinematic"]
    # No published table for the straight grades: bench columns only.
    straight = case_table(_synthetic_summary("slope_straight", "slope", rmse), CASES["slope_straight"])
    assert not any("(paper)" in c for c in straight.columns)
    assert straight["imm_ckf/ckf_kinematic"].tolist() == pytest.approx([0.5] * 6)


def test_two_trucks_with_one_load_are_refused():
    summary = _synthetic_summary("mass_normal", "mass", {("paperlike", 0.0, "ffrls"): 1.0})
    summary = pd.concat([summary, summary.assign(truck_id="truck_009")])
    with pytest.raises(ValueError, match="several trucks with load_kg = 0.0"):
        case_table(summary, CASES["mass_normal"])


def _all_cases_summary(rmse_of) -> pd.DataFrame:
    """A synthetic summary of every case, sensor setting, load and estimator, RMSE ``rmse_of(case, e, load)``."""
    return pd.concat([_synthetic_summary(c.case, c.quantity, {(s, load, e): rmse_of(c, e, load)
                                                               for s in SENSOR_SETTINGS for load in PAPER_LOADS
                                                               for e in c.estimators}) for c in PAPER_CASES])


def test_long_table_has_the_contract_columns_and_the_issues_numbers():
    frame = long_table(_all_cases_summary(lambda c, e, load: 1.0 + load / 1e4))
    assert list(frame.columns[:6]) == ["table", "load_kg", "estimator", "rmse", "paper_rmse", "unit"]
    assert tuple(frame.columns) == LONG_COLUMNS + EXTRA_COLUMNS
    assert list(dict.fromkeys(frame["table"])) == ["Table 3", "Table 4", "Sec. 5.2.2", "Table 5"]
    published = frame[frame["paper_rmse"].notna()]
    for sensors in SENSOR_SETTINGS:
        rows = published[published["sensors"] == sensors]
        found = {key: tuple(g.sort_values("load_kg")["paper_rmse"]) for key, g in rows.groupby(["table", "estimator"])}
        assert found == ISSUE_NUMBERS  # all 24 published values, and nothing else carries one
    assert frame.loc[frame["estimator"].isin(["mffrls_offset", "rls_mf", "imm_ckf_tuned"]), "paper_rmse"].isna().all()
    assert frame.loc[frame["table"] == "Sec. 5.2.2", "paper_rmse"].isna().all()
    assert set(frame.loc[frame["table"].isin(["Table 3", "Table 4"]), "unit"]) == {"kg"}
    assert set(frame.loc[frame["table"].isin(["Table 5", "Sec. 5.2.2"]), "unit"]) == {"deg"}
    assert frame["rmse"].tolist() == pytest.approx([1.0 + load / 1e4 for load in frame["load_kg"]])
    # One row per (table, sensors, load, estimator).
    assert not frame.duplicated(["table", "sensors", "load_kg", "estimator"]).any()
    assert len(frame) == sum(len(c.estimators) for c in PAPER_CASES) * len(SENSOR_SETTINGS) * len(PAPER_LOADS)


def test_differences_name_far_values_and_reversed_rankings():
    # Bench: MFFRLS 10 % above the paper, FFRLS at a tenth of it (so FFRLS ranks first: reversed).
    def rmse(case, estimator, load):
        paper = (case.paper or {}).get(load, {}).get(estimator, 1.0)
        return 1.1 * paper if estimator == "mffrls" else 0.1 * paper

    frame = long_table(_all_cases_summary(rmse), select_cases(["mass_micro"]))
    text = differences(frame)
    assert any(t.startswith("FFRLS differs by more than 25 % at 0 kg: 27 against 270 kg (-90 %)") for t in text)
    assert any(t.startswith("MFFRLS is within 25 % of the paper at every load (+10 %, +10 %, +10 %)") for t in text)
    assert sum(t.startswith("Ranking reversed at") for t in text) == 3


def _mass_diagnostics_stub(value: float) -> pd.DataFrame:
    columns = ["load_kg", "used_share", "downweighted_share", "mean_weight", "outlier_max_weight",
               "accel_offset_mps2", "offset_bias_kg", "inertia_bias_kg"] + [
        f"{e}.{m}" for e in ("ffrls", "mffrls") for m in ("rmse_before_outlier_kg", "bias_before_outlier_kg",
                                                           "rmse_from_outlier_kg", "first_within_5pct_s")]
    return pd.DataFrame({c: [value] * len(PAPER_LOADS) for c in columns}).assign(load_kg=PAPER_LOADS)


def _slope_diagnostics_stub(case) -> pd.DataFrame:
    rows = [("motion", "straight R > 1000 m"), ("motion", "turning R ≤ 250 m"), ("braking", "not braking"),
            ("braking", "braking"), ("faults", "clean"), ("faults", "fault active")]
    table = pd.DataFrame(rows, columns=["condition", "bin"]).assign(n_samples=100, kinematic_error_rms_deg=0.1,
                                                                   speed_rate_noise_var_m2ps4=0.02)
    for e in case.estimators:
        table[f"{e}.slope_rmse_deg"] = 0.5
    return table.assign(**{"imm_ckf.p_kinematic_mean": 0.3, "imm_ckf_tuned.p_kinematic_mean": 0.4})


def test_report_mentions_every_table_and_figure():
    frame = long_table(_all_cases_summary(lambda c, e, load: 2.0 * ((c.paper or {}).get(load, {}).get(e, 1.0))))
    diagnostics = {(c.case, s): _mass_diagnostics_stub(0.5) if c.quantity == "mass" else _slope_diagnostics_stub(c)
                   for c in PAPER_CASES for s in SENSOR_SETTINGS}
    text = report_markdown(frame, PAPER_CASES, diagnostics, list(PAPER_FIGURES), "figures")
    assert all(f"## {c.title}" in text for c in PAPER_CASES)
    assert all(f"](figures/{f.file})" in text for f in PAPER_FIGURES)
    assert all(f"### Fig. {n}: " in text for n in (6, 7, 8, 9, 11, 13, 15, 16))
    # Twice the paper everywhere: every published estimator is named as differing (+100 %), at every load.
    assert text.count("differs by more than 25 %") == 7 and "(+100 %)" in text
    assert "| 3000 | IMM-CKF | 0.331 | 0.662 | +100 % | 0.662 | +100 % |" in text


def test_markdown_holds_every_table():
    tables = paper_tables(_all_cases_summary(lambda c, e, load: 300.0))
    text = tables_markdown(tables)
    assert all(f"## {c.title}" in text for c in PAPER_CASES)
    assert "| paperlike | 3000 | 300 | 222 | 300 | 175 |" in text


def test_figures_cover_the_papers_figures():
    numbers = [f.number for f in PAPER_FIGURES if f.number is not None]
    assert numbers == [6, 7, 8, 9, 11, 13, 15, 16]
    cases = {c.case: c for c in PAPER_CASES}
    for figure in PAPER_FIGURES:
        prefix = f"fig{figure.number:02d}_" if figure.number is not None else "figS"
        assert figure.file.startswith(prefix) and figure.file.endswith(".png")
        assert {v for _h, names in figure.panels for v in names} <= set(cases[figure.case].estimators)
    # Figs. 6/8 unloaded, 7/9 loaded with 5000 kg (the paper's Table 2).
    assert {f.number: f.load_kg for f in PAPER_FIGURES if f.kind == "mass"} == {6: 0.0, 7: 5000.0, 8: 0.0, 9: 5000.0}


def test_micro_acceleration_case_runs_tabulates_draws_and_reports(tmp_path, capsys):
    """One real case (two SUMO runs) through ``massgrade paper``; rerunning it reuses the runs."""
    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--cases", "mass_micro"]) == 0
    assert "## Table 3" in capsys.readouterr().out
    written = pd.read_csv(out / "paper_tables.csv")
    assert tuple(written.columns) == LONG_COLUMNS + EXTRA_COLUMNS
    assert len(written) == len(SENSOR_SETTINGS) * len(PAPER_LOADS) * len(CASES["mass_micro"].estimators)
    assert set(written["table"]) == {"Table 3"} and set(written["sensors"]) == set(SENSOR_SETTINGS)

    # Every rmse is the run's own summary value for that truck.
    for sensors in SENSOR_SETTINGS:
        run_dir = out / f"{experiment_name('mass_micro', sensors)}-seed1"
        summary = load_summary(run_dir).query("quantity == 'mass'")
        merged = written[written["sensors"] == sensors].merge(summary, on=["truck_id", "estimator"],
                                                               suffixes=("", "_run"))
        assert len(merged) == len(PAPER_LOADS) * len(CASES["mass_micro"].estimators)
        np.testing.assert_allclose(merged["rmse"], merged["rmse_run"], rtol=1e-9)
        np.testing.assert_array_equal(merged["load_kg"], merged["load_kg_run"])

    run_dir = out / f"{experiment_name('mass_micro', 'paperlike')}-seed1"
    trucks = read_trucks(run_dir).set_index("truck_id")
    truth = [true_column(name) for name in ("gear", "accel_mps2", "mass_kg")]
    steps = read_steps(run_dir, ["t_s", "truck_id", *truth, "mffrls.mass_kg"])
    row = written[(written["sensors"] == "paperlike") & (written["estimator"] == "mffrls")].set_index("load_kg")
    for truck_id, truck in steps.groupby("truck_id"):
        scored = truck[truck["t_s"] - truck["t_s"].min() >= 10.0]
        # The paper's micro-acceleration: speeding up gently, no gear shift.
        assert scored[true_column("gear")].nunique() == 1
        assert 0.0 < scored[true_column("accel_mps2")].max() <= 0.06 + 1e-9
        # The table's RMSE is the truck's RMSE recomputed from its raw steps.
        error = scored["mffrls.mass_kg"] - scored[true_column("mass_kg")]
        assert row.loc[trucks.loc[truck_id, "load_kg"], "rmse"] == pytest.approx(np.sqrt(np.mean(error**2)))

    # The figures of the case (Figs. 6 and 7) and the report with its table, reasons and figure links.
    drawn = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert drawn == [f.file for f in PAPER_FIGURES if f.case == "mass_micro"]
    report = (out / "paper_report.md").read_text()
    assert f"## {CASES['mass_micro'].title}" in report and "## Table 4" not in report
    assert "| 5000 | MFFRLS | 170 |" in report and "**Why (measured on the bench's runs).**" in report
    assert all(f"](figures/{name})" in report for name in drawn)

    stamp = (run_dir / SUMMARY_FILE).stat().st_mtime_ns
    again = run_paper(out, cases=select_cases(["mass_micro"]))
    assert (run_dir / SUMMARY_FILE).stat().st_mtime_ns == stamp
    pd.testing.assert_frame_equal(again.reset_index(drop=True), written, check_dtype=False)
