"""Running experiments: one run, batches over grids (process pool or Dask), replays of recorded runs.

:mod:`~runner.execute.batch`: every grid point in its own process (pool or Dask), resumable, one dataset
:mod:`~runner.execute.budget`: a recorded run's error budget by sensor error source, and its floors
:mod:`~runner.execute.floors`: oracle batch estimates per trip, the floors of an online estimator
:mod:`~runner.execute.replay`: estimator variants on a recorded run's sensor frames
:mod:`~runner.execute.resynthesis`: a recorded run's sensor frames re-synthesized from its truth, without SUMO
:mod:`~runner.execute.run`: one experiment from scenario to scores in one run directory
"""

from runner.execute.batch import (
    BatchFailedError, BatchItem, batch_items, dask_executor, execute_batch, is_complete, plan_batch, run_batch,
    run_item,
)
from runner.execute.budget import budget_cases, error_budget, fleet_scores, known_sources, select_variants
from runner.execute.replay import checked_variants, default_out_dir, replay_run, run_stepper, trip_codes, variants_key
from runner.execute.resynthesis import recorded_setup, synthesize_chunks
from runner.execute.run import ReportError, prepare_scenario, run_experiment, write_run_report

__all__ = [
    "BatchFailedError", "BatchItem", "ReportError", "batch_items", "budget_cases", "checked_variants", "dask_executor",
    "default_out_dir", "error_budget", "execute_batch", "fleet_scores", "is_complete", "known_sources", "plan_batch",
    "prepare_scenario", "recorded_setup",
    "replay_run", "run_batch", "run_experiment", "run_item", "run_stepper", "select_variants", "synthesize_chunks",
    "trip_codes", "variants_key", "write_run_report",
]
