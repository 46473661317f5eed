"""score_steps with a subset of the summary metrics: the same values as the full scoring, the others NaN."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.metrics.registry import metrics_of
from analysis.metrics.summary import score_steps

SCORING = {"warmup_s": 2.0, "converged_window_s": 3.0, "converged_tolerance": 0.05}


def _steps_and_trucks(rng: np.random.Generator) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Three trips of 150 steps with noisy mass and slope estimates, a few NaN, and their truck table."""
    ids = [f"truck_{i}" for i in range(3)]
    n = 150
    mass = np.repeat([9000.0, 25000.0, 40000.0], n)
    slope = rng.normal(0.0, 0.02, 3 * n)
    estimate = mass * (1.0 + rng.normal(0.0, 0.05, 3 * n))
    estimate[::37] = np.nan
    steps = pd.DataFrame({
        "t_s": np.tile(np.arange(n) * 0.1, 3) + np.repeat([0.0, 4.0, 9.0], n),
        "truck_id": pd.Categorical(np.repeat(ids, n), categories=ids),
        "true.mass_kg": mass, "true.slope_rad": slope,
        "m.mass_kg": estimate, "m.updated": rng.random(3 * n) < 0.7,
        "s.slope_rad": slope + rng.normal(0.0, 0.005, 3 * n),
    })
    trucks = pd.DataFrame({"vehicle_id": ids, "truck_id": ids, "trip": 0, "truck_class": "rigid_6t", "route": "r",
                           "load_kg": 0.0, "mass_true_kg": [9000.0, 25000.0, 40000.0]}).set_index("vehicle_id")
    return steps, trucks


def test_a_metric_subset_equals_the_full_scoring_and_leaves_the_others_nan():
    steps, trucks = _steps_and_trucks(np.random.default_rng(4))
    variants, kinds = {"m": ["mass"], "s": ["slope"]}, {"m": "ffrls", "s": "ckf_kinematic"}
    full = score_steps(steps, variants, kinds, SCORING, trucks)
    subset = score_steps(steps, variants, kinds, SCORING, trucks, metrics=("rmse_pct", "rmse"))
    assert set(subset.columns) == set(full.columns) and len(subset) == len(full) == 6
    for column in ("rmse", "rmse_pct"):
        assert np.array_equal(subset[column].to_numpy(float), full[column].to_numpy(float), equal_nan=True)
    assert full["rmse"].notna().all() and full.loc[full["quantity"] == "mass", "rmse_pct"].notna().all()
    # n_samples is always scored: it decides which trucks have a row
    others = [name for name in metrics_of("summary") if name not in ("rmse", "rmse_pct", "n_samples")]
    assert others and full[others].notna().any().any()
    assert subset[others].isna().all().all()
