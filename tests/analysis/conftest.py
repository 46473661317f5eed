"""A hand-made run directory with known errors, written through the run directory's writers as a run writes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from analysis.rundir import (
    STEPS_DIR, chunk_name, estimate_column, fault_column, sensor_column, true_column, write_chunk, write_experiment,
    write_manifest, write_run_record, write_trucks,
)

#: Scoring of the hand-made run.
SCORING = {"warmup_s": 10.0, "converged_tolerance": 0.05, "converged_window_s": 20.0}
#: Estimator variants of the hand-made run: name -> kind.
VARIANTS = {"m1": "mffrls", "s1": "imm_ckf", "ms": "rls_mf"}
MASS_A, MASS_B = 10_000.0, 20_000.0
SLOPE_ERROR_RAD = 0.01
WARMUP_ERROR = 1.0e6  # every estimate during the warm-up is this far off: scoring must leave it out


def truck_a_mass_error(t_since_departure: np.ndarray) -> np.ndarray:
    """m1 on truck_a: e = 10 kg·k at the k-th second after the warm-up (a ramp), huge before."""
    k = t_since_departure - SCORING["warmup_s"]
    return np.where(k >= 0, 10.0 * k, WARMUP_ERROR)


def _steps() -> pd.DataFrame:
    """truck_a on the road at t = 0..99 s, truck_b at t = 50..149 s, one row per second."""
    parts = []
    for truck, slot, mass, start in (("truck_a", 0, MASS_A, 0.0), ("truck_b", 1, MASS_B, 50.0)):
        t = start + np.arange(100.0)
        since = t - start
        slope = 0.02 * np.sin(t / 7.0)
        if truck == "truck_a":
            m1 = mass + truck_a_mass_error(since)
        else:
            m1 = np.where(since >= SCORING["warmup_s"], mass + 200.0, mass + WARMUP_ERROR)
        parts.append(pd.DataFrame({
            "t_s": t,
            "truck_id": truck,
            "slot": np.int32(slot),
            "edge": "e1",
            true_column("mass_kg"): mass,
            true_column("slope_rad"): slope,
            sensor_column("accel_long_mps2"): 0.1,
            fault_column("burst:accel_long_mps2"): False,
            estimate_column("m1", "mass_kg"): m1,
            estimate_column("m1", "updated"): True,
            estimate_column("s1", "slope_rad"): slope + SLOPE_ERROR_RAD,
            estimate_column("s1", "p_dynamic"): 0.5,
            estimate_column("ms", "mass_kg"): mass - 50.0,
            estimate_column("ms", "slope_rad"): slope - 2 * SLOPE_ERROR_RAD,
        }))
    steps = pd.concat(parts).sort_values(["t_s", "slot"], kind="stable").reset_index(drop=True)
    for column in ("truck_id", "edge"):
        steps[column] = steps[column].astype("category")
    return steps


@pytest.fixture
def hand_made_run(tmp_path) -> Path:
    """A run directory of two trucks and three variants, chunked in three parts, with one stray file."""
    run_dir = tmp_path / "run"
    steps = _steps()
    names = [write_chunk(run_dir, k, pa.Table.from_pandas(steps.iloc[part], preserve_index=False))
             for k, part in enumerate(np.array_split(np.arange(len(steps)), 3))]
    # a half-written temp file and an unlisted chunk: neither is part of the run
    (run_dir / STEPS_DIR / f".{chunk_name(3)}.tmp-1234").write_bytes(b"PAR1 half")
    write_chunk(run_dir, 9, pa.Table.from_pandas(steps.iloc[:5], preserve_index=False))
    write_manifest(run_dir, "complete", names, len(steps), float(steps["t_s"].max()), record_every=1, step_s=1.0)
    write_experiment(run_dir, {
        "run_id": "hand-0123456789",
        "scoring": SCORING,
        "estimators": [{"name": n, "kind": k} for n, k in VARIANTS.items()],
    })
    write_run_record(run_dir, {
        "status": "complete",
        "trouble_by_truck": {"teleports": {"truck_b": 2}, "emergency_stops": {"truck_a": 1}, "collisions": {},
                             "removed_early": ["truck_b"]},
    })
    trucks = pd.DataFrame({
        "truck_id": ["truck_a", "truck_b"], "truck_class": ["rigid_6t", "tractor_40t"],
        "route": ["highway", "coupled"], "load_kg": [4000.0, 5000.0], "mass_true_kg": [MASS_A, MASS_B],
    })
    write_trucks(run_dir, pa.Table.from_pandas(trucks, preserve_index=False))
    return run_dir


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory) -> Path:
    """A tiny real run shared by the analysis tests: four trucks (one per route of the default
    network) for 60 s through libsumo, 10 s warm-up, the paper's faults; no report (the tests make their own)."""
    from runner.experiment.schema import parse_experiment
    from runner.execute.run import run_experiment

    doc = {"name": "tiny", "seed": 5, "run": {"duration_s": 60.0, "report": False}, "fleet": {"n_trucks": 4},
           "faults": "paper",
           "scoring": {"warmup_s": 10.0, "converged_window_s": 10.0}}
    run_dir = tmp_path_factory.mktemp("tiny") / "run"
    run_experiment(parse_experiment(doc, "tiny.toml", Path.cwd()), run_dir, progress=False)
    return run_dir
