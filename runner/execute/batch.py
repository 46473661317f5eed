"""Batch runs: every point of the experiments' grids in its own process, resumable, one dataset.

libsumo allows one simulation per process, so each run goes to a worker
process.  Any :class:`concurrent.futures.Executor` whose workers are separate
processes serves: a ``ProcessPoolExecutor`` of spawned processes by default
(created once per batch, replaced when a worker dies), or a Dask cluster
through :func:`dask_executor` (workers with one thread each); see
:mod:`runner.execute.workers`.

Resume.  A run directory is complete when its ``run.json`` says
``"status": "complete"`` and its ``summary.parquet`` exists; ``run.json``
carries the :attr:`~runner.experiment.schema.Experiment.config_hash` of the run's
resolved experiment.  A complete run with the planned hash is skipped; one
with another hash (the experiment was edited) is run again from scratch, and
so is an incomplete one (a killed batch loses only the runs in flight).
A run that raises is recorded in its ``run.json`` as ``"status": "failed"``
with the error and the traceback, and the other runs go on.  A run whose
pool worker was killed is tried once more, resumed from its checkpoint; lost
again, it fails with that reason.

Outputs of a batch directory ``DIR`` (names: :mod:`analysis.rundir.layout`)::

    DIR/<run>/                     one run directory per grid point
    DIR/summary.parquet            the complete runs' summaries, with a ``run`` column
    DIR/dataset/summary/run=<run>/part-0.parquet      the run's summary.parquet
    DIR/dataset/steps/run=<run>/part-<k>.parquet      the run's step chunks
    DIR/batch.json                 per run: run id, config hash, grid point, status, error

The dataset files are hard links to the runs' own files (a copy where the
batch directory spans file systems), so they cost no disk space; they are
written and read by :mod:`analysis.rundir.dataset`.
"""

from __future__ import annotations

import shutil
import traceback
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from analysis.rundir import (
    RUN_COLUMN, completed_hash, is_run_dir, link_dataset, pool_summaries, write_batch_record, write_run_record,
    write_summary,
)
from estimators.plugins import plugin_dirs, use_plugin_dirs
from runner.execute.workers import LOST, LOST_REASON, process_pool, run_all
from runner.execute.workers import dask_executor as dask_executor  # part of this module's interface
from runner.experiment.grid import load_grid, run_name
from runner.experiment.schema import Experiment


@dataclass(frozen=True)
class BatchItem:
    """One run of a batch: its name (= directory name), directory and resolved experiment."""

    name: str
    run_dir: Path
    experiment: Experiment


@dataclass(frozen=True)
class RunFailure:
    """A run that did not complete: its name, the error and the traceback."""

    name: str
    error: str
    traceback: str


@dataclass
class BatchOutcome:
    """What a batch did.

    Attributes
    ----------
    summary : DataFrame
        Pooled summary of the complete runs (``run`` column first).
    skipped : list of str
        Runs already complete with the planned config hash.
    changed : list of str
        Runs that were complete with another config hash, and were run again.
    ran : list of str
        Runs started by this batch (including ``changed``).
    failures : list of RunFailure
    """

    summary: pd.DataFrame
    skipped: list[str] = field(default_factory=list)
    changed: list[str] = field(default_factory=list)
    ran: list[str] = field(default_factory=list)
    failures: list[RunFailure] = field(default_factory=list)


class BatchFailedError(RuntimeError):
    """Some runs of a batch failed; the others completed and were pooled."""

    def __init__(self, failures: list[RunFailure]):
        self.failures = failures
        listed = "; ".join(f"{f.name}: {f.error}" for f in failures)
        super().__init__(f"{len(failures)} run(s) failed: {listed}")


def plan_batch(experiment_paths: list[str | None], seeds: list[int] | None, out_dir: Path) -> list[BatchItem]:
    """Every grid point of every experiment file, with its run directory ``out_dir/<run name>``.

    Parameters
    ----------
    experiment_paths : list of str or None
        Experiment files (None = the built-in default).
    seeds : list of int, optional
        Seed axis replacing each file's own (its ``[grid] seed`` or ``seed``).
    out_dir : Path
        The batch directory.

    Raises
    ------
    ExperimentError
        An invalid file or grid point: every point is validated here, before
        anything runs.
    ValueError
        Two runs would share a directory.
    """
    return batch_items([e for path in experiment_paths for e in load_grid(path, seeds)], out_dir)


def batch_items(experiments: list[Experiment], out_dir: Path) -> list[BatchItem]:
    """The batch items of resolved experiments: each in ``out_dir/<run name>``.

    The run name is :func:`runner.experiment.grid.run_name`'s.

    Raises
    ------
    ValueError
        Two runs would share a directory.
    """
    items = [BatchItem(run_name(e), Path(out_dir) / run_name(e), e) for e in experiments]
    names = [item.name for item in items]
    clash = next((n for n in names if names.count(n) > 1), None)
    if clash is not None:
        sources = sorted({item.experiment.source for item in items if item.name == clash})
        raise ValueError(f"two runs of the batch would share the directory {clash!r} (from {', '.join(sources)}): "
                         "give the experiments different names")
    return items


def is_complete(item: BatchItem) -> bool:
    """The item's run is complete with the item's config hash (a batch skips it)."""
    return completed_hash(item.run_dir) == item.experiment.config_hash


def run_item(item: BatchItem, import_dirs: tuple[str, ...] = (), retry: bool = False) -> RunFailure | None:
    """Run one batch item in this process (the worker's job); the failure, or None.

    ``import_dirs``: the batch process's plugin directories (:func:`estimators.plugins.plugin_dirs`),
    made importable here first so that a worker imports the estimator kinds the experiment names by import path.
    ``retry``: the item's worker died on the first try: resume the run from its checkpoint when it has one,
    else start it again from an empty directory.
    """
    from runner.execute.run import run_experiment
    from runner.sim.checkpoints import latest_checkpoint

    use_plugin_dirs(import_dirs)
    resume = retry and latest_checkpoint(item.run_dir) is not None
    if retry and not resume:
        shutil.rmtree(item.run_dir, ignore_errors=True)
    try:
        result = run_experiment(item.experiment, item.run_dir, progress=False, resume=resume)
    except Exception as err:
        return RunFailure(item.name, f"{type(err).__name__}: {err}", traceback.format_exc())
    if result.outcome.interrupted:
        return RunFailure(item.name, f"stopped by {result.outcome.interrupted}", "")
    return None


def _failure(item: BatchItem, future: Future | str) -> RunFailure | None:
    """The run's failure from its finished future (or :data:`~runner.execute.workers.LOST`), None if it completed."""
    if future == LOST:
        return RunFailure(item.name, LOST_REASON, "")
    try:
        return future.result()
    except Exception as err:  # the worker could not run it (a Dask KilledWorker, say)
        return RunFailure(item.name, f"{type(err).__name__}: {err}", traceback.format_exc())


def _record_failure(item: BatchItem, failure: RunFailure) -> None:
    write_run_record(item.run_dir, {
        "run_id": item.experiment.run_id,
        "config_hash": item.experiment.config_hash,
        "status": "failed",
        "error": failure.error,
        "traceback": failure.traceback,
    })


def _clear_run_dirs(items: list[BatchItem]) -> None:
    """Remove the directories of runs about to (re)start, so no file of an older run remains.

    Raises
    ------
    ValueError
        A directory holds files but none of a run (``experiment.json``,
        ``manifest.json``, ``run.json``): it is not removed, nor is any other.
    """
    for item in items:
        run_dir = item.run_dir
        if run_dir.is_dir() and any(run_dir.iterdir()) and not is_run_dir(run_dir):
            raise ValueError(f"{run_dir}: exists and is not a massgrade run directory; the batch will not replace "
                             "it (choose another --out or move it)")
    for item in items:
        shutil.rmtree(item.run_dir, ignore_errors=True)


def execute_batch(
    items: list[BatchItem],
    out_dir: Path,
    executor: Executor | None = None,
    workers: int = 2,
    progress: bool = False,
) -> BatchOutcome:
    """Run the items not complete yet, then write the pooled summary, the dataset and ``batch.json``.

    Parameters
    ----------
    items : list of BatchItem
    out_dir : Path
        The batch directory.
    executor : Executor, optional
        Where to run (e.g. :func:`dask_executor`); default a pool of
        ``workers`` spawned processes, created here once.
    workers : int
        Processes of the default pool.
    progress : bool
        A progress bar across runs on stderr (runs done / total, failures).

    Returns
    -------
    BatchOutcome
    """
    out_dir = Path(out_dir)
    hashes = {item.name: completed_hash(item.run_dir) for item in items}
    outcome = BatchOutcome(summary=pd.DataFrame())
    outcome.skipped = [i.name for i in items if hashes[i.name] == i.experiment.config_hash]
    outcome.changed = [i.name for i in items if hashes[i.name] not in (None, i.experiment.config_hash)]
    todo = [i for i in items if i.name not in outcome.skipped]
    outcome.ran = [i.name for i in todo]
    _clear_run_dirs(todo)
    if todo:
        workers = min(workers, len(todo))
        in_flight = workers if executor is None else len(todo)
        bar = tqdm(total=len(items), initial=len(items) - len(todo), unit="run", disable=not progress,
                   dynamic_ncols=True)
        runs = run_all(todo, in_flight, _submit, executor, lambda: process_pool(workers))
        try:
            for item, future in runs:
                failure = _failure(item, future)
                if failure is not None:
                    _record_failure(item, failure)
                    outcome.failures.append(failure)
                bar.update(1)
                bar.set_postfix_str(f"failed={len(outcome.failures)}")
        finally:
            runs.close()
            bar.close()
    failed = {f.name for f in outcome.failures}
    complete = [item for item in items if item.name not in failed]
    runs = {item.name: item.run_dir for item in complete}
    outcome.summary = pool_summaries(runs)
    write_summary(out_dir, outcome.summary)
    link_dataset(out_dir, runs)
    write_batch_record(out_dir, [_batch_record(item, failed) for item in items])
    return outcome


def _submit(executor: Executor, item: BatchItem, retry: bool) -> Future:
    return executor.submit(run_item, item, tuple(plugin_dirs()), retry)


def _batch_record(item: BatchItem, failed: set[str]) -> dict:
    return {
        RUN_COLUMN: item.name,
        "run_id": item.experiment.run_id,
        "config_hash": item.experiment.config_hash,
        "source": item.experiment.source,
        "grid_point": item.experiment.grid_point,
        "status": "failed" if item.name in failed else "complete",
    }


def run_batch(
    items: list[BatchItem],
    out_dir: Path,
    executor: Executor | None = None,
    workers: int = 2,
    progress: bool = False,
) -> pd.DataFrame:
    """:func:`execute_batch`, returning the pooled summary.

    Raises
    ------
    BatchFailedError
        Some runs failed (after the others completed and were pooled).
    """
    outcome = execute_batch(items, out_dir, executor, workers, progress)
    if outcome.failures:
        raise BatchFailedError(outcome.failures)
    return outcome.summary
