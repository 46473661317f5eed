"""Batch runs: every point of the experiments' grids in its own process, resumable, one dataset.

libsumo allows one simulation per process, so each run goes to a worker
process.  Any :class:`concurrent.futures.Executor` whose workers are separate
processes serves: a ``ProcessPoolExecutor`` of spawned processes by default
(created once per batch), or a Dask cluster through
:func:`dask_executor` (workers with one thread each).

Resume.  A run directory is complete when its ``run.json`` says
``"status": "complete"`` and its ``summary.parquet`` exists; ``run.json``
carries the :attr:`~runner.experiment.schema.Experiment.config_hash` of the run's
resolved experiment.  A complete run with the planned hash is skipped; one
with another hash (the experiment was edited) is run again from scratch, and
so is an incomplete one (a killed batch loses only the runs in flight).
A run that raises is recorded in its ``run.json`` as ``"status": "failed"``
with the error and the traceback, and the other runs go on.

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

import multiprocessing
import os
import shutil
import threading
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from collections.abc import Iterator

import pandas as pd
from tqdm import tqdm

from analysis.rundir import (
    RUN_COLUMN, completed_hash, is_run_dir, link_dataset, pool_summaries, write_batch_record, write_run_record,
    write_summary,
)
from estimators.plugins import plugin_dirs, use_plugin_dirs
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
    """The batch items of resolved experiments: each in ``out_dir/<run name>`` (:func:`runner.experiment.grid.run_name`).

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


def run_item(item: BatchItem, import_dirs: tuple[str, ...] = ()) -> RunFailure | None:
    """Run one batch item in this process (the worker's job); the failure, or None.

    ``import_dirs``: the batch process's plugin directories (:func:`estimators.plugins.plugin_dirs`),
    made importable here first so that a worker imports the estimator kinds the experiment names by import path.
    """
    from runner.execute.run import run_experiment

    use_plugin_dirs(import_dirs)
    try:
        result = run_experiment(item.experiment, item.run_dir, progress=False)
    except Exception as err:
        return RunFailure(item.name, f"{type(err).__name__}: {err}", traceback.format_exc())
    if result.outcome.interrupted:
        return RunFailure(item.name, f"stopped by {result.outcome.interrupted}", "")
    return None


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


def _pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_exit_with_parent, initargs=(os.getpid(),))


def _exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """Pool initializer: end this worker when the batch process is gone (killed with SIGKILL, say).

    A pool worker whose parent died would otherwise wait for work forever;
    this one loses its run in flight, as the batch promises, and exits.
    """

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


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
        own = executor is None
        workers = min(workers, len(todo))
        executor = executor or _pool(workers)
        bar = tqdm(total=len(items), initial=len(items) - len(todo), unit="run", disable=not progress,
                   dynamic_ncols=True)
        try:
            for item, future in _run_all(executor, todo, workers if own else len(todo)):
                try:
                    failure = future.result()
                except Exception as err:
                    failure = RunFailure(item.name, f"{type(err).__name__}: {err}", traceback.format_exc())
                if failure is not None:
                    _record_failure(item, failure)
                    outcome.failures.append(failure)
                bar.update(1)
                bar.set_postfix_str(f"failed={len(outcome.failures)}")
        finally:
            bar.close()
            if own:
                executor.shutdown(cancel_futures=True)
    failed = {f.name for f in outcome.failures}
    complete = [item for item in items if item.name not in failed]
    runs = {item.name: item.run_dir for item in complete}
    outcome.summary = pool_summaries(runs)
    write_summary(out_dir, outcome.summary)
    link_dataset(out_dir, runs)
    write_batch_record(out_dir, [_batch_record(item, failed) for item in items])
    return outcome


def _run_all(executor: Executor, items: list[BatchItem], in_flight: int) -> Iterator[tuple[BatchItem, Future]]:
    """Submit the items, at most ``in_flight`` at a time, and yield each with its future as it finishes.

    Keeping no more runs submitted than there are workers means that a stopped
    batch (Ctrl-C) has no queued run left to start while the pool shuts down.
    """
    queue = iter(items)
    pending: dict[Future, BatchItem] = {}

    def submit_next() -> None:
        item = next(queue, None)
        if item is not None:
            pending[executor.submit(run_item, item, tuple(plugin_dirs()))] = item

    for _ in range(max(in_flight, 1)):
        submit_next()
    while pending:
        done, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in done:
            item = pending.pop(future)
            submit_next()
            yield item, future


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


@contextmanager
def dask_executor(address: str, connect_timeout_s: float = 30.0) -> Iterator[Executor]:
    """A ``concurrent.futures`` executor on the Dask cluster whose scheduler is at ``address``.

    Each run needs a worker process of its own (libsumo: one simulation per
    process), so every worker must run one thread: ``dask worker ADDRESS
    --nthreads 1`` (or ``LocalCluster(processes=True, threads_per_worker=1)``).

    Raises
    ------
    ValueError
        No scheduler answers at ``address`` within ``connect_timeout_s``, the
        cluster has no workers, or a worker runs more than one thread.
    """
    from dask.distributed import Client

    try:
        client = Client(address, timeout=connect_timeout_s)
    except OSError as err:  # refused, unreachable, timed out (TimeoutError is an OSError)
        raise ValueError(f"--scheduler {address}: no Dask scheduler answers there ({err}); start one with "
                         f"`dask scheduler` and its workers with `dask worker ADDRESS --nthreads 1`") from None
    with client:
        threads = client.nthreads()
        if not threads:
            raise ValueError(f"--scheduler {address}: the cluster has no workers; start some with "
                             f"`dask worker {address} --nthreads 1`")
        multi = {worker: n for worker, n in threads.items() if n != 1}
        if multi:
            raise ValueError(f"--scheduler {address}: workers {multi} run several threads, but libsumo allows one "
                             f"simulation per process: start them with `dask worker {address} --nthreads 1`")
        yield client.get_executor(pure=False)
