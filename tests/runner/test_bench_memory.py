"""The memory bench: its experiment, and the child's peak RSS read back in the right units."""

import math

import pytest

from runner.bench.loop import TRUCKS_PER_LOOP
from runner.bench.memory import measure, memory_experiment
from runner.experiment.schema import load_experiment


def test_memory_experiment_is_the_default_one_on_enough_loop_roads():
    experiment = memory_experiment(500, 3600.0)
    assert experiment.fleet.n_trucks == 500 and experiment.run.duration_s == 3600.0
    assert len(experiment.network.routes) == math.ceil(500 / TRUCKS_PER_LOOP)
    assert experiment.estimators == load_experiment(None).estimators  # the default estimator set
    assert experiment.fleet.loop_repeats * 7000.0 > 25.0 * 3600.0  # laps enough to stay on the road


@pytest.mark.sumo
def test_measure_reports_the_childs_run_and_a_peak_above_every_sample(tmp_path):
    result = measure(20, 20.0, tmp_path)
    assert result["returncode"] == 0
    assert 0 < result["truck_steps"] <= 20 * 200
    sampled = max(result["recording_bytes"], result["scoring_bytes"], result["report_bytes"])
    # the kernel's peak (KiB → bytes) is at least every VmRSS sample, up to the per-thread RSS counters Linux syncs
    # every 64 page faults (64 pages a thread: a sample can run a few hundred KiB ahead of the recorded peak)
    assert 50e6 < sampled <= result["peak_rss_bytes"] + 2**20 and result["peak_rss_bytes"] < 2e9
    assert (tmp_path / "run" / "report.md").is_file()  # the measured run ends with its report
    assert 0 < result["loop_s"] < result["wall_s"] and result["scoring_s"] >= 0 and result["report_s"] > 0
    assert result["loop_s"] + result["scoring_s"] + result["report_s"] <= result["wall_s"]
