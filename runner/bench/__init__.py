"""Benchmarks (make bench): estimators, the fleet loop, batch speed-up and peak memory.

:mod:`~runner.bench.analysis`: analysis time against loop time (a line of ``make bench-quick``)
:mod:`~runner.bench.batch`: speed-up of a batch on 2 worker processes against 1
:mod:`~runner.bench.estimators`: truck-steps/s of every estimator against its per-truck reference
:mod:`~runner.bench.loop`: truck-steps/s of the estimators and of the whole loop
:mod:`~runner.bench.memory`: peak memory of a long, large run
:mod:`~runner.bench.quick`: ``make bench-quick``: the estimators on every path, one line each
"""

from runner.bench.analysis import analysis_line, bench_analysis
from runner.bench.loop import TRUCKS_PER_LOOP
from runner.bench.memory import measure, memory_experiment
from runner.bench.soak import (
    CHUNK_SPAN_S, MAX_RSS_GROWTH, SoakChecker, covariances, figures, positive_definite, soak, soak_experiment,
    soak_faults,
)

__all__ = [
    "CHUNK_SPAN_S", "MAX_RSS_GROWTH", "TRUCKS_PER_LOOP", "SoakChecker", "analysis_line", "bench_analysis",
    "covariances", "figures", "measure", "memory_experiment", "positive_definite", "soak", "soak_experiment",
    "soak_faults",
]
