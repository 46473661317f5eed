"""Compile (or load from numba's cache) every kernel before it is timed, and say which it was."""

from __future__ import annotations

import time
from dataclasses import dataclass

from estimators.kernels import compiled, using
from estimators.kernels.joint import joint_rows
from estimators.kernels.mass import excited_rows, offset_rows, rls_mf_rows, rls_rows
from estimators.kernels.slope import filter_rows, imm_rows
from estimators.kernels.transient import shift_rows

#: The row kernels the families call (each compiles the scalar kernels it uses).
ROW_KERNELS = (rls_rows, excited_rows, offset_rows, rls_mf_rows, shift_rows, joint_rows, filter_rows, imm_rows)


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did: wall time, and signatures loaded from the cache or compiled."""

    seconds: float
    cache_hits: int
    compiled: int


def _counts() -> tuple[int, int]:
    hits = sum(sum(kernel.stats.cache_hits.values()) for kernel in ROW_KERNELS)
    misses = sum(sum(kernel.stats.cache_misses.values()) for kernel in ROW_KERNELS)
    return hits, misses


def warm_up() -> WarmUp:
    """Step the default bank on a short synthetic log so that every row kernel is ready.

    On the numpy path (or without numba) nothing is compiled: zero counts.
    """
    from estimators.bank import EstimatorBank
    from estimators.synthetic import coupled_log

    if not compiled():
        return WarmUp(0.0, 0, 0)
    hits0, misses0 = _counts()
    start = time.perf_counter()
    log = coupled_log(n=2, duration_s=1.0)
    with using("numba"):
        bank = EstimatorBank.default().bind(log.vehicle)
        for frame in log.frames():
            bank.step(frame)
    hits, misses = _counts()
    return WarmUp(time.perf_counter() - start, hits - hits0, misses - misses0)
