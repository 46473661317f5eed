"""The analysis of a finished run timed part by part (summary, then the report: its shared pass over the
steps, the maps' files, the time series, the comparison), and cProfile's 30 costliest functions
(docs/findings/analysis_scale.md).  Writes the report into RUN_DIR.

Usage: python docs/findings/analysis_profile.py RUN_DIR
"""
import cProfile
import pstats
import sys
import time
from pathlib import Path

import analysis.compare.compare
import analysis.maps.maps
import analysis.metrics.samples
import analysis.report.report
import analysis.report.timeseries
from analysis.metrics.summary import summarize_run
from analysis.report.report import write_report

run = Path(sys.argv[1])
times = {}


def timed(name, function):
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        result = function(*args, **kwargs)
        times[name] = times.get(name, 0.0) + time.perf_counter() - start
        return result
    return wrapper


analysis.metrics.samples.scan_scored = timed("shared pass", analysis.metrics.samples.scan_scored)
analysis.maps.maps.MapPass.write = timed("maps files", analysis.maps.maps.MapPass.write)
analysis.report.timeseries.write_truck_figures = timed("time series", analysis.report.timeseries.write_truck_figures)
analysis.report.report.write_comparison = timed("comparison", analysis.report.report.write_comparison)
profile = cProfile.Profile()
start = time.perf_counter()
profile.enable()
summarize_run(run)
scored = time.perf_counter()
write_report(run)
profile.disable()
print(f"scores_s={scored - start:.1f} report_s={time.perf_counter() - scored:.1f}",
      {name: round(seconds, 1) for name, seconds in times.items()})
pstats.Stats(profile).sort_stats("tottime").print_stats(30)
