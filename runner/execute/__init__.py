"""Running experiments: one run, batches over grids (process pool or Dask), replays of recorded runs.

:mod:`~runner.execute.batch`: every grid point in its own process (pool or Dask), resumable, one dataset
:mod:`~runner.execute.replay`: estimator variants on a recorded run's sensor frames
:mod:`~runner.execute.run`: one experiment from scenario to scores in one run directory
"""

from runner.execute.batch import (
    BatchFailedError, BatchItem, batch_items, dask_executor, execute_batch, is_complete, plan_batch, run_batch,
    run_item,
)
from runner.execute.replay import checked_variants, default_out_dir, replay_run, variants_key
from runner.execute.run import ReportError, run_experiment, write_run_report

__all__ = [
    "BatchFailedError", "BatchItem", "ReportError", "batch_items", "checked_variants", "dask_executor",
    "default_out_dir", "execute_batch", "is_complete", "plan_batch", "replay_run", "run_batch", "run_experiment",
    "run_item", "variants_key", "write_run_report",
]
