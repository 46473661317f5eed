"""Percentile bootstrap confidence intervals of a mean over independent units (trucks).

For values x_1 … x_n (one per truck) the statistic is the mean x̄ = Σ x_i / n.
A resample draws n values with replacement, x̄*_b = mean of the draws,
b = 1 … B; the percentile interval at confidence 1 − α is

    CI = [ q_{α/2}({x̄*_b}), q_{1−α/2}({x̄*_b}) ].

Trucks are the units because the samples of one truck are strongly correlated;
a seeded generator makes the interval reproducible.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator

import numpy as np

#: Largest number of draws resampled at once (memory bound of one block).
_BLOCK_DRAWS = 2_000_000


def bootstrap_means(values: np.ndarray, n_resamples: int, seed: int) -> np.ndarray:
    """The B bootstrap means x̄*_b of ``values`` (1-D, non-empty), drawn in memory-bounded blocks.

    The draws depend only on (n, B, seed): when they fit in one block they
    are made once per combination (:func:`_cached_draws`) and reused for
    every set of values of that size.
    """
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"need a non-empty 1-D array, got shape {x.shape}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples = {n_resamples!r} must be >= 1")
    fits = x.size * n_resamples <= _BLOCK_DRAWS
    blocks = _cached_draws(x.size, n_resamples, seed) if fits else _draws(x.size, n_resamples, seed)
    return np.concatenate([x[draws].mean(axis=1) for draws in blocks])


def _draws(n: int, n_resamples: int, seed: int) -> Iterator[np.ndarray]:
    """The indices drawn with replacement from 0 … n − 1 of the B resamples, block by block (at most
    :data:`_BLOCK_DRAWS` draws each)."""
    rng = np.random.default_rng(seed)
    rows = max(1, _BLOCK_DRAWS // n)
    for start in range(0, n_resamples, rows):
        yield rng.integers(0, n, size=(min(rows, n_resamples - start), n))


@functools.lru_cache(maxsize=16)
def _cached_draws(n: int, n_resamples: int, seed: int) -> tuple[np.ndarray, ...]:
    """:func:`_draws` kept (read-only): one block of at most :data:`_BLOCK_DRAWS` draws."""
    blocks = tuple(_draws(n, n_resamples, seed))
    for block in blocks:
        block.flags.writeable = False
    return blocks


def bootstrap_ci(values: np.ndarray, n_resamples: int = 10_000, confidence: float = 0.95,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (module docstring).

    Raises
    ------
    ValueError
        Empty or non-1-D ``values``, ``n_resamples`` < 1, or ``confidence`` outside (0, 1).
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence = {confidence!r} must be in (0, 1)")
    alpha = 1.0 - confidence
    low, high = np.quantile(bootstrap_means(values, n_resamples, seed), [alpha / 2, 1 - alpha / 2])
    return float(low), float(high)
