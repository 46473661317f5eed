"""End to end through real libsumo: a small fleet, a short run, everything the run directory holds.

Four runs of the same four-truck, two-minute experiment are made once per
module (each a real scenario built with netconvert and driven by libsumo):
``base`` (seed 3), ``repeat`` (seed 3 again), ``other_seed`` (seed 4) and
``decimated`` (seed 3, ``record_every = 5``); the last two without their
report, which ``base`` and ``repeat`` write at the end.  The tests read their files
back with :mod:`analysis.rundir` and pyarrow and check them against the
experiment, against each other and against metrics recomputed here with numpy.
"""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from analysis.rundir import (
    CHUNK_GLOB, KEY_COLUMNS, POSITION_COLUMNS, STEPS_DIR, SUMMARY_FILE, chunk_name, estimate_column, estimate_variant,
    fault_column, load_summary, parse_column, read_experiment, read_manifest, read_run_record, read_steps,
    read_trucks, sensor_column, true_column, vehicle_column, write_run_record,
)
from analysis.metrics.summary import summarize_run
from estimators.bank import EstimatorBank
from estimators.base import FLAG_OUTPUTS
from estimators.frame import FLAGS, SIGNALS, VEHICLE_FIELDS, Frame, VehicleParams
from estimators.registry import create
from runner.experiment.schema import Experiment, parse_experiment
from runner.execute.run import ReportError, run_experiment, write_run_report
from sumo_net.trucks import TRUCK_CLASSES

N_TRUCKS = 4
DURATION_S = 120.0
STEP_S = 0.1
WARMUP_S = 20.0
DECIMATION = 5

BASE_DOC = {
    "name": "e2e",
    "seed": 3,
    "run": {"duration_s": DURATION_S, "step_s": STEP_S, "rows_per_chunk": 400},
    "fleet": {"n_trucks": N_TRUCKS},
    "faults": "paper",
    "scoring": {"warmup_s": WARMUP_S, "converged_window_s": 20.0},
}

#: Truth columns that are not float64: the engaged gear and two switches.
DISCRETE_TRUTH = {true_column("gear"): pa.int8(), true_column("shifting"): pa.bool_(), true_column("brake"): pa.bool_()}
#: Truth columns every consumer of a run relies on.
REQUIRED_TRUTH = tuple(map(true_column, ("mass_kg", "slope_rad", "speed_mps", "accel_mps2", "heading_rad")))


def _document(**changes) -> dict:
    doc = copy.deepcopy(BASE_DOC)
    for table, values in changes.items():
        if isinstance(values, dict):
            doc[table] = {**doc.get(table, {}), **values}
        else:
            doc[table] = values
    return doc


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, tuple[Experiment, Path]]:
    """The four runs of the module: name -> (experiment, run directory)."""
    docs = {
        "base": _document(),
        "repeat": _document(),
        "other_seed": _document(seed=4, run={"report": False}),
        "decimated": _document(run={"record_every": DECIMATION, "report": False}),
    }
    made = {}
    for name, doc in docs.items():
        experiment = parse_experiment(doc, "e2e.toml", Path.cwd())
        run_dir = tmp_path_factory.mktemp(name) / "run"
        run_experiment(experiment, run_dir, progress=False)
        made[name] = (experiment, run_dir)
    return made


@pytest.fixture(scope="module")
def base(runs) -> tuple[Experiment, Path]:
    return runs["base"]


@pytest.fixture(scope="module")
def base_steps(base) -> pd.DataFrame:
    return read_steps(base[1])


def _chunk_files(run_dir: Path) -> list[Path]:
    return sorted((run_dir / STEPS_DIR).glob(CHUNK_GLOB))


# --------------------------------------------------------------------------- layout (also tests/runner/test_run_dir.py)


@pytest.mark.sumo
def test_manifest_lists_every_chunk_and_says_complete(base, base_steps):
    _experiment, run_dir = base
    manifest = read_manifest(run_dir)
    assert manifest["status"] == "complete"
    assert manifest["chunks"] == [p.name for p in _chunk_files(run_dir)]
    assert manifest["chunks"] == [chunk_name(k) for k in range(len(manifest["chunks"]))]
    assert manifest["rows"] == len(base_steps)
    assert manifest["record_every"] == 1 and manifest["step_s"] == STEP_S
    assert manifest["last_t_s"] == pytest.approx(base_steps["t_s"].max())


@pytest.mark.sumo
def test_run_json_reports_a_complete_run(base, base_steps):
    experiment, run_dir = base
    run = read_run_record(run_dir)
    assert run["status"] == "complete" and run["interrupted_by"] is None
    assert run["run_id"] == experiment.run_id
    assert run["steps_done"] == round(DURATION_S / STEP_S)
    assert run["simulated_s"] == pytest.approx(DURATION_S)
    assert run["truck_steps"] == len(base_steps)  # record_every = 1: every truck-step is a row
    assert set(run["sumo_trouble"]) >= {"teleports", "emergency_stops", "collisions", "removed_early"}


@pytest.mark.sumo
def test_experiment_json_keeps_the_document_and_the_run_id(base):
    experiment, run_dir = base
    meta = read_experiment(run_dir)
    assert meta["run_id"] == experiment.run_id
    assert meta["seed"] == 3 and meta["name"] == "e2e"
    assert meta["document"] == BASE_DOC
    assert [v["name"] for v in meta["estimators"]] == [v.name for v in experiment.estimators]


@pytest.mark.sumo
def test_truck_table_has_one_row_per_truck_with_true_mass(base):
    _experiment, run_dir = base
    trucks = read_trucks(run_dir)
    assert len(trucks) == N_TRUCKS and trucks["truck_id"].is_unique
    for row in trucks.itertuples():
        truck = TRUCK_CLASSES[row.truck_class]
        assert 0.0 <= row.load_kg <= truck.max_payload_kg
        assert row.mass_true_kg == pytest.approx(truck.mass_kg(row.load_kg))
    assert {vehicle_column(name) for name in VEHICLE_FIELDS} <= set(trucks.columns)


# --------------------------------------------------------------------------- schema


@pytest.mark.sumo
def test_step_schema_has_every_documented_column_with_its_dtype(base):
    experiment, run_dir = base
    schema = pq.read_schema(_chunk_files(run_dir)[0])
    types = {name: schema.field(name).type for name in schema.names}
    assert schema.names[:5] == list(KEY_COLUMNS) == ["t_s", "truck_id", "slot", "edge", "trip"]
    assert types["t_s"] == pa.float64() and types["slot"] == pa.int32()
    for name in ("truck_id", "edge"):
        assert pa.types.is_dictionary(types[name]) and types[name].value_type == pa.string()
    for name in (*POSITION_COLUMNS, *REQUIRED_TRUTH):
        assert types[name] == pa.float64(), name
    for name, dtype in DISCRETE_TRUTH.items():
        assert types[name] == dtype, name
    truth = [n for n in schema.names if parse_column(n).kind == "true" and n not in DISCRETE_TRUTH]
    assert all(types[n] == pa.float64() for n in truth), truth
    for name in SIGNALS:
        assert types[sensor_column(name)] == pa.float64(), name
    for name in FLAGS:
        assert types[sensor_column(name)] == pa.bool_(), name
    for spec in experiment.faults:
        assert types[fault_column(spec.label)] == pa.bool_(), spec.label
    for variant in experiment.estimators:
        for output in create(variant.kind, **variant.params).outputs:
            expected = pa.bool_() if output in FLAG_OUTPUTS else pa.float64()
            assert types[estimate_column(variant.name, output)] == expected, (variant.name, output)


@pytest.mark.sumo
def test_every_chunk_has_the_same_schema(base):
    _experiment, run_dir = base
    schemas = [pq.read_schema(p) for p in _chunk_files(run_dir)]
    assert all(s.names == schemas[0].names for s in schemas)
    assert all(s.types == schemas[0].types for s in schemas)


@pytest.mark.sumo
def test_one_row_per_truck_and_step_on_the_road(base, base_steps):
    steps = base_steps
    step_index = np.round(steps["t_s"].to_numpy() / STEP_S)
    np.testing.assert_allclose(steps["t_s"].to_numpy(), step_index * STEP_S, rtol=0, atol=1e-9)
    assert not steps.duplicated(["t_s", "truck_id"]).any()
    assert not steps.duplicated(["t_s", "slot"]).any()
    assert steps["truck_id"].nunique() == N_TRUCKS
    for truck_id, rows in steps.groupby("truck_id", observed=True):
        idx = np.round(rows["t_s"].to_numpy() / STEP_S).astype(int)
        assert np.all(np.diff(idx) == 1), f"{truck_id}: gap or repeat in its steps"
        assert rows["slot"].nunique() == 1, f"{truck_id} changed slot"
    assert steps["slot"].between(0, N_TRUCKS - 1).all()
    departs = read_trucks(base[1]).set_index("truck_id")["depart_s"]
    first = steps.groupby("truck_id", observed=True)["t_s"].min()
    assert (first.to_numpy() >= departs.loc[first.index.astype(str)].to_numpy() - 1e-9).all()


@pytest.mark.sumo
def test_true_mass_column_is_each_trucks_mass(base, base_steps):
    _experiment, run_dir = base
    trucks = read_trucks(run_dir).set_index("truck_id")
    expected = trucks.loc[base_steps["truck_id"].astype(str), "mass_true_kg"].to_numpy()
    np.testing.assert_array_equal(base_steps[true_column("mass_kg")].to_numpy(), expected)


@pytest.mark.sumo
def test_torque_outlier_flags_mark_the_rows_where_the_sensor_jumps_by_the_magnitude(base, base_steps):
    experiment, _run_dir = base
    spec = next(s for s in experiment.faults if s.kind == "outlier" and s.signal == "engine_torque_Nm")
    flagged = base_steps[fault_column(spec.label)].to_numpy()
    assert flagged.any()  # the paper's cases hit a seeded half of the fleet within 2 minutes
    offset = (base_steps[sensor_column("engine_torque_Nm")] - base_steps[true_column("engine_torque_Nm")]).to_numpy()
    # gain bias (<= 10 %) and noise move the reading by a few hundred N·m at most; the outlier by 1500
    assert np.all(np.abs(offset[flagged] - spec.magnitude) < 0.5 * spec.magnitude)
    assert np.all(np.abs(offset[~flagged]) < 0.5 * spec.magnitude)


@pytest.mark.sumo
def test_recorded_frames_replay_the_estimators_exactly(base, base_steps):
    """Issue item 4: the sensor columns suffice to rerun every estimator and get the same estimates."""
    experiment, run_dir = base
    trucks = read_trucks(run_dir).set_index("truck_id")
    capacity = N_TRUCKS
    vehicle = VehicleParams.empty(capacity)
    bank = EstimatorBank(experiment.estimators).bind(vehicle)
    outputs = [c for c in base_steps.columns if estimate_variant(c) in {v.name for v in experiment.estimators}]
    replayed = {c: np.empty(len(base_steps)) for c in outputs}
    seen: set[str] = set()
    steps = base_steps.reset_index(drop=True)
    for _, rows in steps.groupby("t_s", sort=True):
        slots = rows["slot"].to_numpy()
        for truck_id, slot in zip(rows["truck_id"].astype(str), slots):
            if truck_id not in seen:
                seen.add(truck_id)
                params = trucks.loc[truck_id]
                vehicle.assign(np.array([slot]), **{name: params[vehicle_column(name)] for name in VEHICLE_FIELDS})
                bank.reset(np.array([slot]))
        frame = Frame.empty(capacity, STEP_S)
        frame.t_s = float(rows["t_s"].iloc[0])
        frame.active[slots] = True
        for name in SIGNALS + FLAGS:
            getattr(frame, name)[slots] = rows[sensor_column(name)].to_numpy()
        estimates = bank.step(frame)
        for column in outputs:
            parsed = parse_column(column)
            replayed[column][rows.index.to_numpy()] = estimates[parsed.variant][parsed.name][slots]
    for column in outputs:
        np.testing.assert_array_equal(replayed[column], steps[column].to_numpy().astype(float), err_msg=column)


# --------------------------------------------------------------------------- summary


@pytest.mark.sumo
def test_summary_has_the_issue_columns_and_one_row_per_truck_estimator_quantity(base, base_steps):
    experiment, run_dir = base
    summary = load_summary(run_dir)
    required = ["run_id", "truck_id", "truck_class", "route", "load_kg", "mass_true_kg", "estimator",
                "quantity", "rmse", "bias", "p95_abs_error", "unit"]
    assert set(required) <= set(summary.columns)
    assert not summary.duplicated(["truck_id", "estimator", "quantity"]).any()
    quantities = {"mass": "mass_kg", "slope": "slope_rad"}
    truck_ids = base_steps["truck_id"].astype(str)
    since = base_steps["t_s"] - base_steps.groupby(truck_ids)["t_s"].transform("min")
    scored = since >= experiment.scoring.warmup_s
    expected = {  # a row per truck with a finite scored estimate (shift_mass has none on a truck with few transients)
        (truck, variant.name, quantity)
        for variant in experiment.estimators
        for quantity, output in quantities.items()
        if output in create(variant.kind, **variant.params).outputs
        for truck in truck_ids[scored & base_steps[f"{variant.name}.{output}"].notna()].unique()
    }
    assert len(expected) > 0.9 * len(experiment.estimators) * truck_ids.nunique()
    assert set(zip(summary["truck_id"], summary["estimator"], summary["quantity"])) == expected
    assert (summary["run_id"] == experiment.run_id).all()
    assert set(summary.loc[summary["quantity"] == "mass", "unit"]) == {"kg"}
    assert set(summary.loc[summary["quantity"] == "slope", "unit"]) == {"deg"}
    trucks = read_trucks(run_dir).set_index("truck_id")
    for column in ("truck_class", "route", "load_kg", "mass_true_kg"):
        assert (summary[column].to_numpy() == trucks.loc[summary["truck_id"], column].to_numpy()).all(), column


@pytest.mark.sumo
@pytest.mark.parametrize("quantity", ["mass", "slope"])
def test_summary_metrics_match_a_numpy_recomputation_from_the_steps(base, base_steps, quantity):
    _experiment, run_dir = base
    summary = load_summary(run_dir)
    variant = "mffrls" if quantity == "mass" else "imm_ckf"
    estimate, truth, scale = {
        "mass": (estimate_column("mffrls", "mass_kg"), true_column("mass_kg"), 1.0),
        "slope": (estimate_column("imm_ckf", "slope_rad"), true_column("slope_rad"), 180.0 / np.pi),
    }[quantity]
    for truck_id in base_steps["truck_id"].astype(str).unique():
        rows = base_steps[base_steps["truck_id"].astype(str) == truck_id]
        t = rows["t_s"].to_numpy()
        keep = t - t.min() >= WARMUP_S
        error = (rows[estimate].to_numpy() - rows[truth].to_numpy())[keep] * scale
        row = summary[(summary["truck_id"] == truck_id) & (summary["estimator"] == variant)
                      & (summary["quantity"] == quantity)].iloc[0]
        assert row["rmse"] == pytest.approx(np.sqrt(np.mean(error**2)), rel=1e-12)
        assert row["bias"] == pytest.approx(np.mean(error), rel=1e-9, abs=1e-12)
        assert row["p95_abs_error"] == pytest.approx(np.percentile(np.abs(error), 95), rel=1e-12)
        assert row["n_samples"] == keep.sum()


@pytest.mark.sumo
def test_summarize_run_rebuilds_the_written_summary(base):
    _experiment, run_dir = base
    pd.testing.assert_frame_equal(summarize_run(run_dir), load_summary(run_dir))


# --------------------------------------------------------------------------- determinism


@pytest.mark.sumo
def test_same_experiment_and_seed_give_a_byte_identical_summary(runs):
    (_, first), (_, second) = runs["base"], runs["repeat"]
    assert (first / SUMMARY_FILE).read_bytes() == (second / SUMMARY_FILE).read_bytes()


@pytest.mark.sumo
def test_same_experiment_and_seed_give_equal_step_chunks(runs):
    (_, first), (_, second) = runs["base"], runs["repeat"]
    assert [p.name for p in _chunk_files(first)] == [p.name for p in _chunk_files(second)]
    for a, b in zip(_chunk_files(first), _chunk_files(second)):
        pd.testing.assert_frame_equal(pd.read_parquet(a), pd.read_parquet(b))
    assert read_trucks(first).equals(read_trucks(second))


@pytest.mark.sumo
def test_a_different_seed_gives_a_different_run(runs):
    (base_exp, base_dir), (other_exp, other_dir) = runs["base"], runs["other_seed"]
    assert base_exp.run_id != other_exp.run_id
    a, b = load_summary(base_dir), load_summary(other_dir)
    assert not (len(a) == len(b) and np.allclose(a["rmse"], b["rmse"]))
    assert not read_trucks(base_dir)["load_kg"].equals(read_trucks(other_dir)["load_kg"])


# --------------------------------------------------------------------------- decimation


@pytest.mark.sumo
def test_record_every_k_keeps_every_kth_step_and_k_times_fewer_rows(runs, base_steps):
    _, decimated_dir = runs["decimated"]
    decimated = read_steps(decimated_dir)
    times = np.unique(decimated["t_s"].to_numpy())
    np.testing.assert_allclose(np.diff(times), DECIMATION * STEP_S, rtol=0, atol=1e-9)
    full_times = np.unique(base_steps["t_s"].to_numpy())
    assert times[0] == full_times[0]  # the first step is recorded
    kept = base_steps[base_steps["t_s"].isin(times)].reset_index(drop=True)
    assert len(decimated) == len(kept)
    assert len(base_steps) / len(decimated) == pytest.approx(DECIMATION, rel=0.02)
    # the loop still steps every 0.1 s: the kept rows are the full run's rows, value for value (in (truck, time)
    # order: a chunk lays its rows out by truck, and the two runs cut their chunks at other times)
    order = ["truck_id", "t_s"]
    decimated, kept = (frame.astype({"truck_id": str}).sort_values(order, kind="stable").reset_index(drop=True)
                       for frame in (decimated, kept))
    pd.testing.assert_frame_equal(decimated, kept, check_categorical=False)
    manifest = read_manifest(decimated_dir)
    assert manifest["record_every"] == DECIMATION and manifest["rows"] == len(decimated)


@pytest.mark.sumo
def test_sumo_trouble_per_truck_in_run_json_reaches_the_summary(base, tmp_path):
    """The small run has no SUMO trouble, so plant some in a copy of its run.json and re-score."""
    _experiment, run_dir = base
    planted = tmp_path / "run"
    shutil.copytree(run_dir, planted)
    record = read_run_record(planted)
    trucks = sorted(read_trucks(planted)["truck_id"])
    record["trouble_by_truck"] = {"teleports": {trucks[0]: 2}, "emergency_stops": {trucks[1]: 1},
                                  "collisions": {}, "removed_early": [trucks[0]]}
    write_run_record(planted, record)
    per_truck = summarize_run(planted).groupby("truck_id")[
        ["sumo_teleports", "sumo_emergency_stops", "sumo_collisions", "removed_early"]].first()
    assert per_truck.loc[trucks[0]].tolist() == [2, 0, 0, True]
    assert per_truck.loc[trucks[1]].tolist() == [0, 1, 0, False]
    assert per_truck.drop(index=trucks[:2]).sum().tolist() == [0, 0, 0, 0]


# --------------------------------------------------------------------------- the report at the end of the run


@pytest.mark.sumo
def test_a_run_ends_with_its_report_linking_figures_that_exist(base, runs):
    experiment, run_dir = base
    report = (run_dir / "report.md").read_text()
    assert experiment.run_id in report and "## Fleet table" in report and "## Maps" in report
    links = [line.split("](")[1].rstrip(")") for line in report.splitlines() if line.startswith("![")]
    assert links and all((run_dir / link).is_file() for link in links)
    assert (run_dir / "report.html").is_file() and (run_dir / "maps" / "edges.csv").is_file()
    assert not (runs["decimated"][1] / "report.md").exists()  # [run] report = false


@pytest.mark.sumo
def test_the_report_says_what_it_wrote(base, capsys):
    _experiment, run_dir = base
    files = write_run_report(run_dir, progress=True)
    assert files[:2] == [run_dir / "report.md", run_dir / "report.html"]
    assert capsys.readouterr().err.startswith(f"massgrade: wrote {run_dir / 'report.md'} and report.html (")


@pytest.mark.sumo
def test_a_failing_report_keeps_the_run_and_says_how_to_remake_it(tmp_path):
    doc = _document(run={"duration_s": 30.0}, fleet={"n_trucks": 2}, scoring={"warmup_s": 5.0})
    run_dir = tmp_path / "run"
    (run_dir / "report.md").mkdir(parents=True)  # the report cannot be written over a directory
    with pytest.raises(ReportError, match=r"the run itself is complete .* re-make it with: massgrade report ") as err:
        run_experiment(parse_experiment(doc, "e2e.toml", Path.cwd()), run_dir, progress=False)
    assert isinstance(err.value.__cause__, OSError) and str(run_dir) in str(err.value)
    assert read_run_record(run_dir)["status"] == "complete"
    assert len(load_summary(run_dir)) > 0
