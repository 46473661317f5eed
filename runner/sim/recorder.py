"""Chunked parquet recording: one row per truck and recorded step.

Each step the runner hands the recorder one ``(capacity,)`` array per column
(truth, sensor readings, every estimator's outputs).  The recorder gathers the
occupied slots of each into a row buffer (one gather per column, nothing
per truck); every ``steps_per_chunk`` recorded steps the buffer becomes
``steps/part-NNNNN.parquet``, written atomically.  After every chunk
``manifest.json`` is rewritten (atomically) with the chunks done and the last
simulated time, so a run that is killed leaves every completed chunk readable
and says where it stopped.

Parquet encoding and the file write run on a background thread (pyarrow
releases the GIL) from the filled buffer, while the loop fills a second one;
at most one chunk is in flight, and :meth:`close` waits for it.
"""

from __future__ import annotations

from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from collections.abc import Mapping, Sequence

import numpy as np
import pyarrow as pa

from analysis.rundir import chunk_name, write_chunk, write_manifest

#: Row-buffer columns the recorder adds itself (besides the declared ones).
_KEYS = {"t_s": np.float64, "truck_id": np.int32, "slot": np.int32, "edge": np.int32}


class ChunkedRecorder:
    """Buffer per-step slot arrays and write them as parquet chunks.

    Parameters
    ----------
    run_dir : Path
        Run directory; chunks go to ``run_dir/steps``.
    columns : mapping of str to numpy dtype
        Every recorded column and its dtype, in output order.
    capacity : int
        Slots per step.
    step_s : float
        Simulation step, s.
    record_every : int
        Keep one step in ``record_every`` (decimation for long runs; 1 keeps
        every step, which is what replaying the estimators needs).
    rows_per_chunk : int
        Slot-rows per chunk: a chunk holds ``rows_per_chunk // capacity``
        recorded steps, of which only the occupied slots are written.
        Memory: two buffers of ``rows_per_chunk`` rows × columns.
    truck_ids : sequence of str
        Names of the truck codes passed to :meth:`add`.
    edge_names : list of str
        Names of the edge codes; may grow during the run (read at each flush).
    """

    def __init__(
        self,
        run_dir: Path,
        columns: Mapping[str, np.dtype],
        capacity: int,
        step_s: float,
        record_every: int,
        rows_per_chunk: int,
        truck_ids: Sequence[str],
        edge_names: list[str],
    ):
        if record_every < 1:
            raise ValueError(f"record_every must be >= 1, got {record_every}")
        self.run_dir = Path(run_dir)
        self.columns = dict(columns)
        self.capacity = capacity
        self.step_s = step_s
        self.record_every = record_every
        self.steps_per_chunk = max(1, rows_per_chunk // capacity)
        self._truck_ids = pa.array(list(truck_ids), type=pa.string())
        self._edge_names = edge_names
        self._allocate()
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="massgrade-recorder")
        self._in_flight: Future | None = None
        self.chunk_names: list[str] = []
        self.chunks: list[str] = []
        self.rows_written = 0
        self.last_t_s: float | None = None

    def _allocate(self) -> None:
        rows = self.steps_per_chunk * self.capacity
        dtypes = {**_KEYS, **self.columns}
        self._sets = [{name: np.zeros(rows, dtype=dtype) for name, dtype in dtypes.items()} for _ in range(2)]
        self._buffer = self._sets[0]
        self._steps = 0
        self._rows = 0

    def __getstate__(self) -> dict:
        """Pickled right after a flush (a checkpoint): no buffers, no writer thread.

        Every chunk handed off so far counts as written: a checkpoint is only
        used once its last chunk is listed in the manifest.
        """
        if self._steps:
            raise RuntimeError("a recorder can only be pickled right after a flush")
        state = {k: v for k, v in self.__dict__.items() if k not in ("_writer", "_in_flight", "_sets", "_buffer")}
        state["chunks"] = list(self.chunk_names)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._allocate()
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="massgrade-recorder")
        self._in_flight = None

    def wants(self, step_index: int) -> bool:
        """Whether ``step_index`` is a recorded step under the decimation."""
        return step_index % self.record_every == 0

    def add(
        self,
        t_s: float,
        active: np.ndarray,
        truck_code: np.ndarray,
        edge_code: np.ndarray,
        values: Mapping[str, np.ndarray],
    ) -> bool:
        """Buffer the occupied slots of one step at simulated time ``t_s``.

        ``values`` must hold every declared column.  Returns True when this
        step filled the buffer and a chunk was handed to the writer (the
        moment the loop may checkpoint).
        """
        slots = np.flatnonzero(active)
        start, stop = self._rows, self._rows + slots.size
        buffer = self._buffer
        buffer["t_s"][start:stop] = t_s
        buffer["slot"][start:stop] = slots
        buffer["truck_id"][start:stop] = truck_code[slots]
        buffer["edge"][start:stop] = edge_code[slots]
        for name in self.columns:
            buffer[name][start:stop] = values[name][slots]
        self._rows = stop
        self._steps += 1
        self.last_t_s = t_s
        if self._steps == self.steps_per_chunk:
            self.flush()
            return True
        return False

    def flush(self, status: str = "running") -> None:
        """Hand the buffered steps to the writer thread as one chunk (if any)."""
        table = index = None
        if self._steps:
            rows, buffer = self._rows, self._buffer
            edges = pa.array(self._edge_names, type=pa.string())
            arrays = {
                "t_s": pa.array(buffer["t_s"][:rows]),
                "truck_id": pa.DictionaryArray.from_arrays(pa.array(buffer["truck_id"][:rows]), self._truck_ids),
                "slot": pa.array(buffer["slot"][:rows]),
                "edge": pa.DictionaryArray.from_arrays(pa.array(buffer["edge"][:rows]), edges),
            }
            arrays.update({column: pa.array(buffer[column][:rows]) for column in self.columns})
            table = pa.table(arrays)
            index = len(self.chunk_names)
            self.chunk_names.append(chunk_name(index))
        self._wait()  # the other buffer's chunk is on disk: that buffer is free again
        self._in_flight = self._writer.submit(self._write, table, index, self.last_t_s, status)
        if table is not None:
            self._buffer = self._sets[1] if self._buffer is self._sets[0] else self._sets[0]
            self._steps = self._rows = 0

    def close(self, status: str = "complete") -> None:
        """Write what is buffered, wait for the writer and mark the manifest ``status``."""
        self.flush(status)
        self._wait()
        self._writer.shutdown()

    def _wait(self) -> None:
        if self._in_flight is not None:
            self._in_flight.result()  # re-raises a failed write here, in the loop's thread
            self._in_flight = None

    def _write(self, table: pa.Table | None, index: int | None, last_t_s: float | None, status: str) -> None:
        if table is not None:
            self.chunks.append(write_chunk(self.run_dir, index, table))
            self.rows_written += table.num_rows
        write_manifest(self.run_dir, status, self.chunks, self.rows_written, last_t_s, self.record_every, self.step_s)
