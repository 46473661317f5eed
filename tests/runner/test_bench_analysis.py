"""The analysis bench: its line, the sums it reports, and a kept run analysed again."""

import math
import re

import pytest

from runner.bench.analysis import analysis_line, bench_analysis


@pytest.mark.sumo
@pytest.mark.slow
def test_bench_analysis_times_a_small_run_and_prints_the_issues_line(tmp_path):
    result = bench_analysis(tmp_path, n_trucks=6, sim_s=60.0)
    assert 0 < result["truck_steps"] <= 6 * 600 and result["loop_s"] > 0
    assert math.isclose(result["analysis_s"], result["scores_s"] + result["report_s"])
    assert math.isclose(result["ratio"], result["analysis_s"] / result["loop_s"])
    assert result["scores_s"] > 0 and result["report_s"] > 0 and result["cpu_ratio"] > 0
    assert (tmp_path / "run" / "report.md").is_file()
    line = analysis_line(result)
    assert re.fullmatch(r"analysis trucks=6 sim_s=60 loop_s=[\d.]+ analysis_s=[\d.]+ ratio=[\d.]+ "
                        r"scores_s=[\d.]+ report_s=[\d.]+ cpu_ratio=[\d.]+", line)
    again = bench_analysis(tmp_path, reuse=True)  # the kept run analysed once more, its loop not run again
    assert (again["trucks"], again["sim_s"], again["loop_s"], again["truck_steps"]) == (
        6, result["sim_s"], result["loop_s"], result["truck_steps"])
    assert again["analysis_s"] > 0 and math.isnan(again["cpu_ratio"])
