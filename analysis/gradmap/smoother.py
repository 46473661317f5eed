"""Fixed-interval smoothing of a recorded causal slope estimate: the Rauch–Tung–Striebel backward pass.

A causal slope filter reports at step k its filtered mean β̂_{k|k} and
variance P_{k|k}; it follows a change of grade with a lag (the steady-state
time constant of the tuned filters is about 0.7 s, 10-15 m at highway
speed).  Built offline, a map may use the future as well.  The slope filters
model the grade as a random walk, β_{k+1} = β_k + w_k with Var w_k = q Δt_k,
so the filter's one-step prediction is β̂_{k+1|k} = β̂_{k|k} and
P_{k+1|k} = P_{k|k} + q Δt_k, and the RTS backward pass on the recorded
moments is

.. math::

    C_k = \\frac{P_{k|k}}{P_{k|k} + q\\,\\Delta t_k}, \\qquad
    \\hat\\beta_{k|n} = \\hat\\beta_{k|k} + C_k\\,(\\hat\\beta_{k+1|n} - \\hat\\beta_{k|k}), \\qquad
    P_{k|n} = P_{k|k} + C_k^2\\,(P_{k+1|n} - P_{k+1|k}),

from β̂_{n|n}, P_{n|n} at the end of the record.  This is the exact smoother
of the filter's slope marginal; it ignores the filter's speed state and its
speed–slope covariance, which the recording does not hold (so the smoothed
variance is an approximation).  Steps whose recorded mean or variance is not
finite are skipped: the recursion carries over them.

Chosen over re-running a filter offline on the recorded sensor frames because
it smooths *any* recorded slope estimator with a variance output (IMM,
dynamic or a user's own), needs only its two columns, and leaves the
estimator's own modelling — the one being mapped — untouched.
"""

from __future__ import annotations

import numpy as np


def rts_random_walk(mean: np.ndarray, var: np.ndarray, dt_s: np.ndarray, q: float) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed mean and variance of tracks stored as columns (module docstring).

    Parameters
    ----------
    mean, var : ndarray (T, M)
        Filtered β̂_{k|k} (rad) and P_{k|k} (rad²) of M tracks over T steps,
        NaN where a track has no value (padding after its end included).
    dt_s : ndarray (T, M)
        Δt_k from step k to the next step of the same track, s.
    q : float
        Spectral density of the grade's random walk, rad²/s (> 0).

    Returns
    -------
    (ndarray, ndarray)
        β̂_{k|n} and P_{k|n}, NaN where the input is.
    """
    if not q > 0:
        raise ValueError(f"q = {q!r}: the random walk's spectral density must be > 0 (rad²/s)")
    mean, var = np.asarray(mean, dtype=float), np.asarray(var, dtype=float)
    present = np.isfinite(mean) & np.isfinite(var)
    smooth_mean, smooth_var = np.where(present, mean, np.nan), np.where(present, var, np.nan)
    next_mean = np.full(mean.shape[1], np.nan)   # β̂_{k+1|n} of the next present step of each track
    next_var = np.full(mean.shape[1], np.nan)    # P_{k+1|n}
    gap = np.zeros(mean.shape[1])                # time from step k to that next present step, s
    for k in range(mean.shape[0] - 1, -1, -1):
        here = present[k]
        later = here & np.isfinite(next_mean)
        predicted = var[k, later] + q * gap[later]
        gain = var[k, later] / predicted
        smooth_mean[k, later] = mean[k, later] + gain * (next_mean[later] - mean[k, later])
        smooth_var[k, later] = var[k, later] + gain * gain * (next_var[later] - predicted)
        next_mean[here], next_var[here] = smooth_mean[k, here], smooth_var[k, here]
        gap[here] = 0.0
        if k:
            gap += np.nan_to_num(dt_s[k - 1])
    return smooth_mean, smooth_var
