"""Where a batch's runs execute: a pool of spawned processes, or a Dask cluster; and what happens when a worker dies.

A pool worker killed mid-run (SIGKILL, the out-of-memory killer) breaks the
whole ``ProcessPoolExecutor``: every run in flight is lost with it.
:func:`run_all` then starts a new pool and submits each lost run once more
(the job resumes it from its checkpoint); a run lost a second time is
reported as :data:`LOST` and the batch goes on with the others.  A Dask
scheduler re-runs the task of a worker that died on another worker by
itself; when it gives up, the future raises ``KilledWorker``, which the batch
records as the run's failure.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

#: The result :func:`run_all` gives a run whose worker died on both tries.
LOST = "lost"
#: Why such a run failed.
LOST_REASON = "its worker process died twice (killed, or out of memory)"


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes that end when this process is gone."""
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


def run_all(items: list, in_flight: int, submit: Callable[[Executor, object, bool], Future],
            executor: Executor | None = None, new_pool: Callable[[], Executor] | None = None,
            ) -> Iterator[tuple[object, Future | str]]:
    """Submit the items, at most ``in_flight`` at a time; yield each with its finished future as it ends.

    Keeping no more runs submitted than there are workers means that a stopped
    batch (Ctrl-C) has no queued run left to start while the pool shuts down.

    Parameters
    ----------
    items : list
        The batch items.
    in_flight : int
        Most items submitted at once.
    submit : callable
        ``submit(executor, item, retry)`` -> the item's future; ``retry`` is
        True for the second try of an item whose worker died.
    executor : Executor, optional
        Where to run (a Dask executor, say); default: a pool from ``new_pool``,
        owned here: replaced when a worker dies, shut down at the end.
    new_pool : callable, optional
        A fresh process pool (:func:`process_pool`), when ``executor`` is None.

    Yields
    ------
    (item, Future or LOST)
    """
    own = executor is None
    executor = new_pool() if own else executor
    queue, pending, retried = deque(items), {}, set()

    def fill() -> None:
        while queue and len(pending) < max(in_flight, 1):
            item = queue.popleft()
            pending[submit(executor, item, id(item) in retried)] = item

    try:
        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = own and any(isinstance(f.exception(), BrokenProcessPool) for f in done)
            finished = [f for f in pending if f.done() and not isinstance(f.exception(), BrokenProcessPool)]
            for future in finished if broken else done:
                yield pending.pop(future), future
            if broken:
                lost, pending = list(pending.values()), {}
                executor.shutdown(wait=False, cancel_futures=True)
                executor = new_pool()
                for item in reversed(lost):
                    if id(item) in retried:
                        yield item, LOST
                    else:
                        retried.add(id(item))
                        queue.appendleft(item)
            fill()
    finally:
        if own:
            executor.shutdown(cancel_futures=True)


@contextmanager
def dask_executor(address: str, connect_timeout_s: float = 30.0) -> Iterator[Executor]:
    """A ``concurrent.futures`` executor on the Dask cluster whose scheduler is at ``address``.

    Each run needs a worker process of its own (libsumo: one simulation per
    process), so every worker must run one thread: ``dask worker ADDRESS
    --nthreads 1`` (or ``LocalCluster(processes=True, threads_per_worker=1)``).
    A ``tls://`` address uses Dask's own security configuration
    (``distributed.comm.tls.*``: CA file, certificate and key; see the README).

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
