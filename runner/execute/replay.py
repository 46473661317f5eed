"""Replay a recorded run: estimator variants (the run's own or new ones) on its recorded sensor frames.

No SUMO runs.  The recorded ``sensor.*`` columns of every step chunk are fed,
with each row's recorded slot, through a :class:`runner.logs.frames.FrameStepper`
whose bank state carries from chunk to chunk, so only one chunk is in memory
at a time.  With the run's own variants each estimator sees exactly the
arrays it saw in the run, and the replayed estimates are bit-identical to the
recorded ones.

The output directory reads like a live run's (:mod:`analysis.rundir.runs`), so
``massgrade summary``, ``map``, ``conditions`` and ``compare`` work on it::

    experiment.json   the run's record with the replayed variants, a new run id
                      ``<run id>-replay-<key>`` and a ``replay`` entry (source run)
    run.json          the run's trouble counts plus a ``replay`` entry: truck-steps,
                      wall time, truck-steps/s, variants checked against the recording,
                      columns that differ
    trucks.parquet    copied
    scenario/         copied
    manifest.json     chunks written so far, status running / the run's final status
    steps/part-NNNNN.parquet   one per recorded chunk, same rows in the same order:
                      every recorded column that is not an estimate (truth, positions,
                      sensor frames, fault flags) copied, then the replayed estimates
    summary.parquet   :func:`analysis.metrics.summary.summarize_run` of the replay

Sensor columns are **copied**, not linked: the replay directory stands on its
own (the default run's steps take about 200 MB) and stays valid when the
source run is deleted or re-run.  ``<key>`` is a content hash of the replayed
variants; the default output directory is ``RUN_DIR/replay-<key>``.
``run.json`` and ``summary.parquet`` are written last, and an earlier
replay's are removed first, so a replay stopped half-way leaves no results
that analysis (or a resuming batch) could take for finished ones.

A replayed variant whose settings (kind, params, mass source) equal those of
a recorded variant of the same name, and whose mass source is itself such a
variant (or the true mass), is *checked*: its replayed columns must equal the
recorded ones bit for bit.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from analysis.rundir.runs import chunk_paths, read_json, read_trucks
from analysis.metrics.summary import summarize_run
from estimators.bank import TRUE_MASS, VariantSpec
from estimators.frame import FLAGS, SIGNALS, VEHICLE_FIELDS
from estimators.registry import REGISTRY
from sumo_net.files import write_atomically, write_json, write_parquet
from runner.logs.frames import FrameStepper, LogError
from runner.sim.recorder import MANIFEST, STEPS_DIR

#: Prefix of the default output directory inside the run directory.
REPLAY_PREFIX = "replay-"


def variants_key(variants: list[VariantSpec]) -> str:
    """Content hash (10 hex digits) of a list of variants: same variants, same key."""
    blob = json.dumps([dataclasses.asdict(v) for v in variants], sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:10]


def default_out_dir(run_dir: Path, variants: list[VariantSpec]) -> Path:
    """``RUN_DIR/replay-<key>``."""
    return Path(run_dir) / f"{REPLAY_PREFIX}{variants_key(variants)}"


def recorded_variants(meta: dict) -> list[VariantSpec]:
    """The variants of a run's ``experiment.json`` record."""
    return [VariantSpec(**v) for v in meta["estimators"]]


def checked_variants(replayed: list[VariantSpec], recorded: list[VariantSpec]) -> list[str]:
    """Names of the replayed variants that must reproduce the recording (module docstring)."""
    as_recorded = {v.name: json.dumps(dataclasses.asdict(v), sort_keys=True, default=list) for v in recorded}
    checked: list[str] = []
    for spec in sorted(replayed, key=lambda s: REGISTRY[s.kind][0].needs_mass):  # mass sources first
        same = as_recorded.get(spec.name) == json.dumps(dataclasses.asdict(spec), sort_keys=True, default=list)
        source_ok = not REGISTRY[spec.kind][0].needs_mass or spec.mass_source in (TRUE_MASS, *checked)
        if same and source_ok:
            checked.append(spec.name)
    return [v.name for v in replayed if v.name in checked]


@dataclass(frozen=True)
class ReplayOutcome:
    """What a replay did.

    Attributes
    ----------
    out_dir : Path
    run_id : str
        The replay's run id.
    truck_steps : int
        Rows replayed.
    wall_s : float
        Wall time of the replay itself (reading, stepping, writing chunks), s.
    checked : list of str
        Variants compared with the recording.
    differing : list of str
        Estimate columns of checked variants that differ from the recording.
    """

    out_dir: Path
    run_id: str
    truck_steps: int
    wall_s: float
    checked: list[str]
    differing: list[str]

    @property
    def truck_steps_per_s(self) -> float:
        """Replayed truck-steps per second of wall time."""
        return self.truck_steps / self.wall_s if self.wall_s > 0 else float("nan")


def _copy_file(source: Path, target: Path) -> None:
    write_atomically(target, lambda tmp: shutil.copyfile(source, tmp))


def _truck_codes(column: pa.ChunkedArray, code_of: dict[str, int]) -> np.ndarray:
    """Truck codes (positions in the run's truck table) of a dictionary-encoded ``truck_id`` column."""
    array = column.combine_chunks()
    lookup = np.array([code_of[name] for name in array.dictionary.to_pylist()], dtype=np.int64)
    return lookup[array.indices.to_numpy()]


def _categorical(table: pa.Table) -> list[str]:
    """The dictionary-typed columns (truck, edge): the only ones worth parquet's dictionary encoding.

    Trying it on the float columns (which then fall back to plain encoding) takes most of a write's time.
    """
    return [f.name for f in table.schema if pa.types.is_dictionary(f.type)]


def _write_manifest(out_dir: Path, chunks: list[str], rows: int, last_t_s: float | None, status: str,
                    step_s: float) -> None:
    """``manifest.json`` in the recorder's layout (:class:`runner.sim.recorder.ChunkedRecorder`)."""
    write_json(out_dir / MANIFEST, {"status": status, "chunks": chunks, "rows": rows, "last_t_s": last_t_s,
                                    "record_every": 1, "step_s": step_s, "updated_unix_s": round(time.time(), 3)})


def _replay_chunk(table: pa.Table, stepper: FrameStepper, step_s: float, code_of: dict[str, int],
                  checked: list[str], recorded_names: set[str], differing: set[str]) -> pa.Table:
    """One recorded chunk with its estimates replayed; adds the checked columns that differ to ``differing``."""
    signals = {name: table[f"sensor.{name}"].to_numpy() for name in SIGNALS + FLAGS}
    estimates = stepper.step_rows(table["t_s"].to_numpy(), step_s, table["slot"].to_numpy(),
                                  _truck_codes(table["truck_id"], code_of), signals)
    for column, values in estimates.items():
        if column.rpartition(".")[0] in checked and (column not in table.column_names or not np.array_equal(
                values, table[column].to_numpy(), equal_nan=True)):
            differing.add(column)  # an output the recording lacks (recorded by older code) differs too
    replayed = table.select([c for c in table.column_names if c.rpartition(".")[0] not in recorded_names])
    for column, values in estimates.items():
        replayed = replayed.append_column(column, pa.array(values))
    return replayed


def _replay_chunks(paths: list[Path], stepper: FrameStepper, out_dir: Path, step_s: float, code_of: dict[str, int],
                   checked: list[str], recorded_names: set[str]) -> tuple[list[str], int, float | None, set[str]]:
    """Replay the chunks in order, reading the next one and writing the last one while this one is stepped.

    ``manifest.json`` lists a chunk once it is written.  Returns the chunks written, the rows, the last
    time and the differing columns.
    """
    written, rows, last_t, differing = [], 0, None, set()
    with ThreadPoolExecutor(max_workers=2) as io:
        reading = io.submit(pq.read_table, paths[0]) if paths else None
        writing = None
        for k, path in enumerate(paths):
            table = reading.result()
            if k + 1 < len(paths):
                reading = io.submit(pq.read_table, paths[k + 1])
            replayed = _replay_chunk(table, stepper, step_s, code_of, checked, recorded_names, differing)
            if writing is not None:
                written.append(writing.result().name)
                _write_manifest(out_dir, written, rows, last_t, "running", step_s)
            writing = io.submit(write_parquet, out_dir / STEPS_DIR / path.name, replayed,
                                use_dictionary=_categorical(replayed))
            rows += table.num_rows
            last_t = float(table["t_s"][-1].as_py()) if table.num_rows else last_t
        if writing is not None:
            written.append(writing.result().name)
            _write_manifest(out_dir, written, rows, last_t, "running", step_s)
    return written, rows, last_t, differing


def replay_run(run_dir: str | Path, variants: list[VariantSpec] | None = None,
               out_dir: str | Path | None = None) -> ReplayOutcome:
    """Re-run estimator variants on a recorded run's sensor frames into a run-shaped directory.

    Parameters
    ----------
    run_dir : path
        A run directory recorded with ``record_every = 1``.
    variants : list of VariantSpec, optional
        Variants to run (validated); default the run's own.
    out_dir : path, optional
        Where to write (module docstring); default :func:`default_out_dir`.

    Raises
    ------
    FileNotFoundError
        ``run_dir`` is not a run directory.
    LogError
        The run was recorded with ``record_every`` > 1, or ``out_dir`` is the run directory.
    """
    run_dir = Path(run_dir)
    meta = read_json(run_dir, "experiment.json")
    every = meta["run"]["record_every"]
    if every != 1:
        raise LogError(f"{run_dir}: experiment.json: [run] record_every = {every}: only one step in {every} "
                       "was recorded; replaying needs every step (record_every = 1)")
    recorded = recorded_variants(meta)
    variants = list(variants) if variants is not None else recorded
    out_dir = Path(out_dir) if out_dir is not None else default_out_dir(run_dir, variants)
    if out_dir.resolve() == run_dir.resolve():
        raise LogError(f"--out {out_dir}: is the run directory being replayed; give another directory")
    key = variants_key(variants)
    run_id = f"{meta['run_id']}-replay-{key}"
    trucks = read_trucks(run_dir)
    code_of = {str(t): k for k, t in enumerate(trucks["truck_id"])}
    vehicles = {code_of[str(row["truck_id"])]: {f: float(row[f"vehicle.{f}"]) for f in VEHICLE_FIELDS}
                for row in trucks.to_dict("records")}
    step_s, capacity = meta["run"]["step_s"], meta["run"]["capacity"] or len(trucks)
    stepper = FrameStepper(variants, vehicles, capacity)
    checked = checked_variants(variants, recorded)
    source = {"run_dir": str(run_dir), "run_id": meta["run_id"], "variants_key": key}

    out_dir.mkdir(parents=True, exist_ok=True)
    for finished in ("summary.parquet", "run.json"):  # an earlier replay's results: not this one's until it ends
        (out_dir / finished).unlink(missing_ok=True)
    write_json(out_dir / "experiment.json", {**meta, "run_id": run_id, "replay": source,
                                             "estimators": [dataclasses.asdict(v) for v in variants]})
    _copy_file(run_dir / "trucks.parquet", out_dir / "trucks.parquet")
    for path in sorted((run_dir / "scenario").glob("*")):
        _copy_file(path, out_dir / "scenario" / path.name)
    _write_manifest(out_dir, [], 0, None, "running", step_s)

    t0 = time.perf_counter()
    written, rows, last_t, differing = _replay_chunks(chunk_paths(run_dir), stepper, out_dir, step_s, code_of,
                                                      checked, {v.name for v in recorded})
    wall_s = time.perf_counter() - t0
    for stale in (out_dir / STEPS_DIR).glob("part-*.parquet"):
        if stale.name not in written:  # from an earlier, longer replay into the same directory
            stale.unlink()
    status = read_json(run_dir, MANIFEST)["status"]
    outcome = ReplayOutcome(out_dir, run_id, rows, wall_s, checked,
                            [c for c in stepper.columns if c in differing])
    _write_manifest(out_dir, written, rows, last_t, status, step_s)
    run_record = read_json(run_dir, "run.json")
    write_json(out_dir / "run.json", {
        **run_record, "run_id": run_id, "status": status,
        "replay": {**source, "truck_steps": rows, "wall_s": round(wall_s, 3),
                   "truck_steps_per_s": round(outcome.truck_steps_per_s, 1),
                   "checked_variants": checked, "differing_columns": outcome.differing},
    })
    summary = summarize_run(out_dir)
    write_parquet(out_dir / "summary.parquet", pa.Table.from_pandas(summary, preserve_index=False))
    return outcome
