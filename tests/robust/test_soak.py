"""The soak (runner.bench.soak): its checks catch what they claim, a short soak passes, the full one is ``slow``."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from estimators.frame import MAP_SIGNALS, SIGNALS
from estimators.registry import create
from runner.bench.soak import (
    CHUNK_SPAN_S, MAX_RSS_GROWTH, SoakChecker, covariances, figures, positive_definite, run_soak, soak_experiment,
    soak_faults,
)
from runner.experiment.schema import load_experiment


def test_positive_definite_of_scalars_2x2_and_full_matrices():
    asymmetric = np.eye(3) + np.triu(np.full((3, 3), 0.1), 1)
    full = np.stack([np.eye(3), np.diag([1.0, -1.0, 1.0]), np.full((3, 3), np.nan), asymmetric])
    assert positive_definite((full,)).tolist() == [True, False, False, False]
    assert positive_definite((np.array([1.0, 0.0, -1.0, np.nan]),)).tolist() == [True, False, False, False]
    p00, p01, p11 = np.array([2.0, 1.0, 1.0, np.inf]), np.array([1.0, 1.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0, 1.0])
    assert positive_definite((p00, p01, p11)).tolist() == [True, False, True, False]


def test_the_faults_cover_every_signal_with_every_kind():
    faults = soak_faults()
    assert {(f.signal, f.kind) for f in faults} == {(s, k) for s in SIGNALS if s not in MAP_SIGNALS
                                                   for k in ("outlier", "burst", "dropout", "stuck")}


def test_the_checker_counts_a_nan_estimate_and_a_covariance_that_is_not_positive_definite():
    estimator = create("imm_ckf")
    estimator._allocate(3)  # the state of three slots, without a vehicle (the checker reads only covariances)
    estimator.reset(np.arange(3))
    found = covariances(estimator)
    assert found, "the IMM filter holds covariances"
    name, attributes = next(iter(found.items()))
    getattr(estimator, attributes[0])[..., 1] = -1.0  # truck 1's covariance is no longer positive definite
    loop = SimpleNamespace(slots=SimpleNamespace(active=np.array([True, True, False])),
                           components=SimpleNamespace(bank=SimpleNamespace(estimators_={"v": estimator})))
    lines = []
    checker = SoakChecker(step_s=0.1, marks_s=(0.1, 0.2), sample_every_s=0.1, log=lines.append)
    checker(loop, {"v": {"slope_rad": np.array([np.nan, 0.0, 0.0]), "reset": np.zeros(3, bool)}})
    assert checker.nan_estimates == 0  # truck 0 not yet supported since it entered
    estimates = {"v": {"slope_rad": np.array([np.nan, np.nan, np.nan]), "reset": np.array([False, False, True])}}
    checker(loop, estimates)
    assert checker.nan_estimates == 1  # truck 1, finite before; truck 0 never was; truck 2 is not on the road
    assert checker.non_positive_definite >= 1 and checker.truck_steps == 4
    assert any(f"v.{name} not SPD" in example for example in checker.examples)
    assert len(checker.rss_samples) == len(lines) == 2 and lines[-1].startswith("t=0s truck_steps=4 nan_estimates=1")
    assert all(peak >= 1e6 for _, _, peak in checker.rss_samples) and set(checker.rss_marks) == {0.1, 0.2}


def test_a_withheld_flag_excuses_the_nan_of_its_own_quantity_only():
    estimator = create("joint_ekf")
    estimator._allocate(2)
    estimator.reset(np.arange(2))
    loop = SimpleNamespace(slots=SimpleNamespace(active=np.array([True, True])),
                           components=SimpleNamespace(bank=SimpleNamespace(estimators_={"v": estimator})))
    checker = SoakChecker(step_s=0.1, marks_s=(0.1, 0.2))
    finite = {"mass_kg": np.full(2, 2e4), "slope_rad": np.zeros(2), "slope_withheld": np.zeros(2, bool)}
    checker(loop, {"v": finite})
    withheld = np.array([True, False])  # truck 0's slope withheld by the report rule, truck 1's not
    checker(loop, {"v": {"mass_kg": np.array([np.nan, 2e4]), "slope_rad": np.full(2, np.nan),
                         "slope_withheld": withheld}})
    assert checker.nan_estimates == 2  # truck 0's mass (not its quantity's flag) and truck 1's slope
    assert sorted(example.split(" on ")[0] for example in checker.examples) == ["v.mass_kg NaN", "v.slope_rad NaN"]


def test_a_chunk_covers_at_most_a_quarter_hour_so_both_row_buffers_are_used_in_the_first_hour():
    small, large = soak_experiment(50, 7200.0), soak_experiment(500, 7200.0)
    recorded_s = small.run.step_s * small.run.record_every
    assert small.run.rows_per_chunk == 50 * round(CHUNK_SPAN_S / recorded_s) and CHUNK_SPAN_S <= 900.0
    assert large.run.rows_per_chunk == load_experiment(None).run.rows_per_chunk  # 500 rows/s: 250,000 in 500 s


@pytest.mark.sumo
def test_a_short_soak_passes(tmp_path):
    checker = run_soak(4, 120.0, tmp_path)
    line, ok = figures(checker, 4, 120.0, 1.0)
    assert ok, (line, checker.examples)
    assert checker.truck_steps > 1000 and checker.covariances_checked > checker.truck_steps
    assert line.endswith("PASS") and "nan_estimates=0" in line and "non_spd=0" in line


@pytest.mark.sumo
@pytest.mark.slow
@pytest.mark.long
def test_the_full_soak(tmp_path):
    """500 trucks, two simulated hours (``make soak`` prints the same figures)."""
    checker = run_soak(500, 7200.0, tmp_path)
    line, ok = figures(checker, 500, 7200.0, 1.0)
    assert ok, (line, checker.examples)
    assert checker.rss_growth() < MAX_RSS_GROWTH
