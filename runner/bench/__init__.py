"""Benchmarks (make bench): estimators, the fleet loop, batch speed-up and peak memory.

:mod:`~runner.bench.analysis`: analysis time against loop time (a line of ``make bench-quick``)
:mod:`~runner.bench.batch`: speed-up of a batch on 2 worker processes against 1
:mod:`~runner.bench.estimators`: truck-steps/s of every estimator against its per-truck reference
:mod:`~runner.bench.loop`: truck-steps/s of the estimators and of the whole loop
:mod:`~runner.bench.memory`: peak memory of a long, large run
:mod:`~runner.bench.quick`: ``make bench-quick``: the estimators on every path, one line each
:mod:`~runner.bench.soak`: ``make soak``: a long, large run with faults on every sensor, checked live
"""

from estimators.exports import lazy_exports

__all__ = [
    "CHUNK_SPAN_S", "MAX_RSS_GROWTH", "TRUCKS_PER_LOOP", "SoakChecker", "analysis_line", "bench_analysis",
    "covariances", "figures", "measure", "memory_experiment", "positive_definite", "run_soak", "soak_experiment",
    "soak_faults",
]

# lazy, so that ``python -m runner.bench.<module>`` finds its module not yet imported by the package
__getattr__, __dir__ = lazy_exports(__name__, __all__, {
    "runner.bench.analysis": ("analysis_line", "bench_analysis"),
    "runner.bench.loop": ("TRUCKS_PER_LOOP",),
    "runner.bench.memory": ("measure", "memory_experiment"),
    "runner.bench.soak": ("CHUNK_SPAN_S", "MAX_RSS_GROWTH", "SoakChecker", "covariances", "figures",
                          "positive_definite", "run_soak", "soak_experiment", "soak_faults"),
})
