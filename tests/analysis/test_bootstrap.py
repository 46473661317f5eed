"""analysis.metrics.bootstrap against closed forms and normal theory.

* Two values {0, 1}: a resample mean is 0, ½ or 1 with probabilities ¼, ½, ¼,
  so the 95 % percentile interval is exactly [0, 1]; a single value x gives [x, x].
* Many i.i.d. normal values: the percentile interval of the mean approaches
  x̄ ± z₀.₉₇₅·s/√n (z₀.₉₇₅ = 1.95996).
* The same seed draws the same resamples for every array of the same length,
  so the bootstrap means are linear in the values: means(x + y) = means(x) + means(y).
* Kept or drawn afresh (one block of draws or several), the draws are the seeded
  generator's: the means are those of the explicit resamples, to the bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.metrics.bootstrap import bootstrap_ci, bootstrap_means

Z975 = 1.959964


def test_two_point_sample_gives_the_exact_percentile_interval():
    assert bootstrap_ci(np.array([0.0, 1.0]), n_resamples=20_000, seed=1) == (0.0, 1.0)
    means = bootstrap_means(np.array([0.0, 1.0]), 40_000, seed=2)
    assert set(np.unique(means)) == {0.0, 0.5, 1.0}
    assert np.mean(means == 0.5) == pytest.approx(0.5, abs=0.01)
    assert bootstrap_ci(np.array([3.25]), n_resamples=100) == (3.25, 3.25)


@pytest.mark.parametrize("n, sigma", [(200, 1.0), (1000, 3.0)])
def test_interval_of_many_normal_values_matches_normal_theory(n, sigma):
    x = np.random.default_rng(n).normal(5.0, sigma, n)
    low, high = bootstrap_ci(x, n_resamples=20_000, seed=7)
    half = Z975 * x.std(ddof=1) / math.sqrt(n)
    assert low < x.mean() < high
    assert low == pytest.approx(x.mean() - half, abs=0.05 * half)
    assert high == pytest.approx(x.mean() + half, abs=0.05 * half)


def test_a_higher_confidence_gives_a_wider_interval_and_the_seed_fixes_it():
    x = np.random.default_rng(0).exponential(2.0, 60)
    narrow, wide = bootstrap_ci(x, 5000, 0.8, seed=3), bootstrap_ci(x, 5000, 0.99, seed=3)
    assert wide[0] < narrow[0] < narrow[1] < wide[1]
    assert bootstrap_ci(x, 5000, seed=3) == bootstrap_ci(x, 5000, seed=3)
    assert bootstrap_ci(x, 5000, seed=3) != bootstrap_ci(x, 5000, seed=4)


def test_same_seed_same_resamples_for_arrays_of_one_length():
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=37), rng.normal(size=37)
    np.testing.assert_allclose(bootstrap_means(x + y, 3000, seed=11),
                               bootstrap_means(x, 3000, seed=11) + bootstrap_means(y, 3000, seed=11), atol=1e-12)


@pytest.mark.parametrize("n", [48, 1200])  # 48 x 2000 draws fit one kept block; 1200 x 2000 take two, drawn afresh
def test_the_means_are_those_of_the_seeded_resamples_whether_the_draws_are_kept_or_not(n):
    x = np.random.default_rng(2).normal(size=n)
    rng, rows = np.random.default_rng(7), max(1, 2_000_000 // n)
    expected = np.concatenate([x[rng.integers(0, n, size=(min(rows, 2000 - start), n))].mean(axis=1)
                               for start in range(0, 2000, rows)])
    for _ in range(2):  # the second call reads the kept draws (n = 48)
        np.testing.assert_array_equal(bootstrap_means(x, 2000, seed=7), expected)


@pytest.mark.parametrize("call, message", [
    (lambda: bootstrap_ci(np.array([]), 10), "non-empty"),
    (lambda: bootstrap_ci(np.ones((2, 2)), 10), "1-D"),
    (lambda: bootstrap_ci(np.ones(3), 0), "n_resamples"),
    (lambda: bootstrap_ci(np.ones(3), 10, confidence=1.0), "confidence"),
])
def test_bad_input_is_named(call, message):
    with pytest.raises(ValueError, match=message):
        call()
