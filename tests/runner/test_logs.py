"""FrameStepper: a run's recorded frames stepped without SUMO give the run's estimates; tables are read by suffix."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.rundir import read_experiment, read_steps, read_trucks, sensor_column, vehicle_column
from estimators.bank import VariantSpec
from estimators.frame import FLAGS, SIGNALS, VEHICLE_FIELDS
from runner.experiment.schema import parse_experiment
from runner.logs.frames import FrameStepper, LogError
from runner.logs.log_file import read_table
from runner.execute.run import run_experiment


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    doc = {"name": "logs", "seed": 7, "run": {"duration_s": 40.0}, "fleet": {"n_trucks": 3}, "faults": "paper"}
    out = tmp_path_factory.mktemp("logs") / "run"
    run_experiment(parse_experiment(doc, "logs.toml", Path.cwd()), out, progress=False)
    return out


def _stepper_inputs(run_dir):
    steps = read_steps(run_dir)
    trucks = read_trucks(run_dir)["truck_id"].astype(str).tolist()
    code = steps["truck_id"].astype(str).map({t: k for k, t in enumerate(trucks)}).to_numpy()
    signals = {name: steps[sensor_column(name)].to_numpy() for name in SIGNALS + FLAGS}
    records = read_trucks(run_dir).to_dict("records")
    vehicles = {k: {f: r[vehicle_column(f)] for f in VEHICLE_FIELDS} for k, r in enumerate(records)}
    variants = [VariantSpec(**v) for v in read_experiment(run_dir)["estimators"]]
    return steps, code, signals, vehicles, variants


@pytest.mark.sumo
def test_one_slot_per_truck_in_two_calls_gives_the_runs_estimates(run_dir):
    steps, code, signals, vehicles, variants = _stepper_inputs(run_dir)
    stepper = FrameStepper(variants, vehicles, capacity=len(vehicles))  # slot = truck code, not the run's slots
    t = steps["t_s"].to_numpy()
    half = int(np.flatnonzero(t >= 20.0)[0])  # a step boundary: the bank state must carry across the calls
    parts = [stepper.step_rows(t[s], 0.1, code[s], code[s], {n: v[s] for n, v in signals.items()})
             for s in (slice(0, half), slice(half, None))]
    for column in ("mffrls.mass_kg", "imm_ckf.slope_rad", "imm_ckf.p_kinematic", "rls_mf.slope_rad", "ffrls.gated"):
        replayed = np.concatenate([p[column] for p in parts])
        np.testing.assert_allclose(replayed, steps[column].to_numpy(), rtol=1e-12, atol=1e-15)
    assert set(stepper.columns) == {c for c in steps.columns if c.rpartition(".")[0] in {v.name for v in variants}}


@pytest.mark.sumo
def test_a_slot_taken_by_another_truck_starts_fresh(run_dir):
    """Truck B entering the slot truck A had: B's estimates equal B's alone, from its first row."""
    steps, code, signals, vehicles, variants = _stepper_inputs(run_dir)
    a, b = (code == 0), (code == 1)
    rows = np.r_[np.flatnonzero(a), np.flatnonzero(b)]
    t = np.r_[steps["t_s"].to_numpy()[a], 1000.0 + steps["t_s"].to_numpy()[b]]
    slot = np.zeros(len(rows), dtype=np.int64)
    shared = FrameStepper(variants, vehicles, 1).step_rows(t, 0.1, slot, code[rows],
                                                           {n: v[rows] for n, v in signals.items()})
    alone = FrameStepper(variants, vehicles, 1).step_rows(t[a.sum():], 0.1, slot[a.sum():], code[b],
                                                          {n: v[b] for n, v in signals.items()})
    np.testing.assert_array_equal(shared["mffrls.mass_kg"][a.sum():], alone["mffrls.mass_kg"])
    np.testing.assert_array_equal(shared["imm_ckf.slope_rad"][a.sum():], alone["imm_ckf.slope_rad"])


def test_read_table_by_suffix(tmp_path):
    frame = pd.DataFrame({"time_s": [0.0, 0.1], "speed_mps": [10.0, 10.5]})
    frame.to_csv(tmp_path / "log.csv", index=False)
    frame.to_parquet(tmp_path / "log.parquet")
    pd.testing.assert_frame_equal(read_table(tmp_path / "log.csv"), frame)
    pd.testing.assert_frame_equal(read_table(tmp_path / "log.parquet"), frame)
    (tmp_path / "log.xlsx").write_text("x")
    with pytest.raises(LogError, match=r"log\.xlsx: unknown file type '\.xlsx' \(use \.csv or \.parquet\)"):
        read_table(tmp_path / "log.xlsx")
    with pytest.raises(FileNotFoundError, match="absent.csv"):
        read_table(tmp_path / "absent.csv")
