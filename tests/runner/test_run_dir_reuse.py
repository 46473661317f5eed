"""A run started in the directory of an earlier one: until it ends, nothing there says "complete"."""

from pathlib import Path

import pandas as pd
import pytest

from analysis.compare.compare import read_summary
from analysis.rundir import (
    EXPERIMENT_FILE, RUN_FILE, SCENARIO_DIR, SUMMARY_FILE, completed_hash, write_run_record, write_summary,
)
from runner.experiment.schema import parse_experiment
from runner.execute.run import run_experiment


@pytest.mark.sumo
def test_a_run_stopped_before_its_end_leaves_no_earlier_runs_results(tmp_path, monkeypatch):
    experiment = parse_experiment({"name": "reuse", "run": {"duration_s": 5.0}, "fleet": {"n_trucks": 1}},
                                  "reuse.toml", Path.cwd())
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    write_run_record(run_dir, {"run_id": experiment.run_id, "config_hash": experiment.config_hash,
                               "status": "complete"})
    write_summary(run_dir, pd.DataFrame({"an earlier run's summary": [1.0]}))
    assert completed_hash(run_dir) == experiment.config_hash  # what a resuming batch would skip

    def killed(*args, **kwargs):
        raise KeyboardInterrupt  # the run dies while driving

    monkeypatch.setattr("runner.execute.run.simulate", killed)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(experiment, run_dir, progress=False)
    assert not (run_dir / RUN_FILE).exists() and completed_hash(run_dir) is None
    with pytest.raises(FileNotFoundError, match=SUMMARY_FILE):
        read_summary(run_dir)
    assert (run_dir / EXPERIMENT_FILE).is_file() and (run_dir / SCENARIO_DIR).is_dir()  # the new run had started
