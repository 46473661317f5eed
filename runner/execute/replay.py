"""Replay a recorded run: estimator variants (the run's own or new ones) on its recorded sensor frames.

No SUMO runs.  The recorded ``sensor.*`` columns of every step chunk are fed,
with each row's recorded slot, through a :class:`runner.logs.frames.FrameStepper`
whose bank state carries from chunk to chunk, so only one chunk is in memory
at a time.  With the run's own variants each estimator sees exactly the
arrays it saw in the run, and the replayed estimates are bit-identical to the
recorded ones.

The output directory reads like a live run's (:mod:`analysis.rundir`), so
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
own and stays valid when the source run is deleted or re-run (the cost in
disk space: docs/findings/run_directory.md).  ``<key>`` is a content hash of the replayed
variants; the default output directory is ``RUN_DIR/replay-<key>``.
``run.json`` and ``summary.parquet`` are written last, and an earlier
replay's are removed first, so a replay stopped half-way leaves no results
that analysis (or a resuming batch) could take for finished ones.

A replayed variant whose settings (kind, params with its preset expanded, mass source) equal those of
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
import pyarrow.compute as pc

from analysis.metrics.summary import summarize_run
from analysis.rundir import (
    CHUNK_GLOB, EXPERIMENT_FILE, SCENARIO_DIR, STEPS_DIR, TRIP_COLUMN, TRUCKS_FILE, chunk_index, chunk_paths,
    estimate_variant, read_chunk, read_experiment, read_manifest, read_run_record, read_trucks, remove_results,
    replay_dir_name, sensor_column, time_order, vehicle_column, write_chunk, write_experiment, write_manifest,
    write_run_record, write_summary,
)
from estimators.bank import TRUE_MASS, VariantSpec, validate_variants
from estimators.frame import FLAGS, MAP_SIGNALS, SIGNALS, VEHICLE_FIELDS
from estimators.registry import estimator_class
from runner.logs.frames import FrameStepper, LogError
from runner.sim.grade_lookup import GradeMapLookup
from runner.truck import SensorConfig
from sumo_net.files import write_atomically
from sumo_net.fleet import read_fleet, trip_vehicle_id
from sumo_net.scenario import Scenario


def variants_key(variants: list[VariantSpec]) -> str:
    """Content hash (10 hex digits) of a list of variants: same variants, same key."""
    blob = json.dumps([v.settings() for v in variants], sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:10]


def default_out_dir(run_dir: Path, variants: list[VariantSpec]) -> Path:
    """``RUN_DIR/replay-<key>``."""
    return Path(run_dir) / replay_dir_name(variants_key(variants))


def recorded_variants(meta: dict) -> list[VariantSpec]:
    """The variants of a run's ``experiment.json`` record."""
    return [VariantSpec(**v) for v in meta["estimators"]]


def checked_variants(replayed: list[VariantSpec], recorded: list[VariantSpec]) -> list[str]:
    """Names of the replayed variants that must reproduce the recording (module docstring)."""
    as_recorded = {v.name: json.dumps(v.settings(), sort_keys=True, default=list) for v in recorded}
    needs_mass = {spec.name: estimator_class(spec.kind).needs_mass for spec in replayed}
    checked: list[str] = []
    for spec in sorted(replayed, key=lambda s: needs_mass[s.name]):  # mass sources first
        same = as_recorded.get(spec.name) == json.dumps(spec.settings(), sort_keys=True, default=list)
        source_ok = not needs_mass[spec.name] or spec.mass_source in (TRUE_MASS, *checked)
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


def trip_codes(table: pa.Table, code_of: dict[str, int]) -> np.ndarray:
    """Trip codes (rows of the run's truck table) of a chunk's rows, from its ``truck_id`` and ``trip`` columns."""
    array = table["truck_id"].combine_chunks()
    names = array.dictionary.to_pylist()
    trucks = array.indices.to_numpy()
    trips = table[TRIP_COLUMN].to_numpy() if TRIP_COLUMN in table.column_names else np.zeros(len(trucks), int)
    span = int(trips.max(initial=0)) + 1
    pairs, inverse = np.unique(trucks.astype(np.int64) * span + trips, return_inverse=True)  # one key per (truck, trip)
    lookup = np.array([code_of[trip_vehicle_id(names[t], int(k))] for t, k in zip(pairs // span, pairs % span)],
                      dtype=np.int64)
    return lookup[inverse.ravel()]


def run_stepper(meta: dict, trucks, variants: list[VariantSpec]) -> tuple[FrameStepper, dict[str, int]]:
    """A :class:`FrameStepper` of ``variants`` over the run's trips, and each trip's code (its row in ``trucks``)."""
    code_of = {str(t): k for k, t in enumerate(trucks["vehicle_id"])}
    vehicles = {k: {f: float(row.get(vehicle_column(f), np.nan)) for f in VEHICLE_FIELDS}
                for k, row in enumerate(trucks.to_dict("records"))}
    truck_of = dict(enumerate(trucks["truck_id"].astype(str)))
    capacity = meta["run"]["capacity"] or trucks["truck_id"].nunique()
    signals = SensorConfig(**meta["sensors"]).frame_signals(grade_map="estimation" in meta)
    return FrameStepper(variants, vehicles, capacity, truck_of, signals), code_of


def _start_out_dir(run_dir: Path, out_dir: Path, record: dict) -> None:
    """Clear an earlier replay's results, write ``experiment.json``, copy the trucks and the scenario."""
    out_dir.mkdir(parents=True, exist_ok=True)
    remove_results(out_dir)  # an earlier replay's: not this one's until it ends
    write_experiment(out_dir, record)
    _copy_file(run_dir / TRUCKS_FILE, out_dir / TRUCKS_FILE)
    for path in sorted((run_dir / SCENARIO_DIR).glob("*")):
        _copy_file(path, out_dir / SCENARIO_DIR / path.name)
    write_manifest(out_dir, "running", [], 0, None, 1, record["run"]["step_s"])


@dataclass(frozen=True)
class _ReplayMap:
    """A grade map for a replay: its lookup and half the length of each trip's truck, by trip code, m."""

    lookup: GradeMapLookup
    half_length_m: np.ndarray

    def signals(self, table: pa.Table, trip_codes: np.ndarray) -> dict[str, np.ndarray]:
        """``map_grade_rad`` and ``map_grade_std_rad`` of a chunk's rows (:mod:`runner.sim.grade_lookup`)."""
        edges = table["edge"].combine_chunks()
        if not pa.types.is_dictionary(edges.type):
            edges = edges.dictionary_encode()
        grade, std = self.lookup.rows_slopes(edges.indices.to_numpy(zero_copy_only=False), edges.dictionary.to_pylist(),
                                             table["lane_pos_m"].to_numpy(), self.half_length_m[trip_codes])
        return {"map_grade_rad": grade, "map_grade_std_rad": std}


def _replay_map(run_dir: Path, grade_map: str | Path, trucks) -> _ReplayMap:
    """The grade map checked against the run's network, with the trucks' half lengths by trip code."""
    lookup = GradeMapLookup.read(grade_map)
    scenario = Scenario.from_dir(run_dir / SCENARIO_DIR)
    lookup.check_edges(scenario.net_file)
    fleet = read_fleet(scenario.route_file)
    return _ReplayMap(lookup, np.array([fleet[str(v)].truck.length_m / 2.0 for v in trucks["vehicle_id"]]))


def _replay_chunk(table: pa.Table, stepper: FrameStepper, code_of: dict[str, int], step_s: float,
                  checked: list[str], recorded_names: set[str],
                  grade_map: _ReplayMap | None = None) -> tuple[pa.Table, set[str]]:
    """One recorded chunk with its estimates replaced by the replayed ones; the checked columns that differ.

    The rows are stepped in recorded order (:func:`analysis.rundir.time_order`), one frame per step;
    :func:`analysis.rundir.write_chunk` lays them out again.  An output the recording lacks (recorded by
    older code) differs too.  With ``grade_map`` the frames get its signals, which replace any recorded
    ``sensor.map_grade_*`` columns.
    """
    table = table.take(pa.array(time_order(table["t_s"].to_numpy(), table["slot"].to_numpy())))
    signals = {name: table[sensor_column(name)].to_numpy() for name in SIGNALS + FLAGS
               if sensor_column(name) in table.column_names}  # an older recording lacks the optional signals
    codes = trip_codes(table, code_of)
    if grade_map is not None:
        signals.update(grade_map.signals(table, codes))
        table = table.drop_columns([sensor_column(n) for n in MAP_SIGNALS if sensor_column(n) in table.column_names])
        for name in MAP_SIGNALS:
            table = table.append_column(sensor_column(name), pa.array(signals[name]))
    estimates = stepper.step_rows(table["t_s"].to_numpy(), step_s, table["slot"].to_numpy(), codes, signals)
    differing = {column for column, values in estimates.items() if estimate_variant(column) in checked and (
        column not in table.column_names or not np.array_equal(values, table[column].to_numpy(), equal_nan=True))}
    replayed = table.select([c for c in table.column_names if estimate_variant(c) not in recorded_names])
    for column, values in estimates.items():
        replayed = replayed.append_column(column, pa.array(values))
    return replayed, differing


def _replay_chunks(run_dir: Path, stepper: FrameStepper, out_dir: Path, code_of: dict[str, int], step_s: float,
                   checked: list[str], recorded_names: set[str],
                   grade_map: _ReplayMap | None = None) -> tuple[list[str], int, float | None, set[str]]:
    """Replay the chunks in order, reading the next one and writing the last one while this one is stepped.

    ``manifest.json`` lists a chunk once it is written.  Returns the chunks written, the rows, the last
    time and the differing columns.
    """
    paths = chunk_paths(run_dir)
    written, rows, last_t, differing = [], 0, None, set()
    with ThreadPoolExecutor(max_workers=2) as io:
        reading = io.submit(read_chunk, paths[0]) if paths else None
        writing = None
        for k, path in enumerate(paths):
            table = reading.result()
            if k + 1 < len(paths):
                reading = io.submit(read_chunk, paths[k + 1])
            replayed, differ = _replay_chunk(table, stepper, code_of, step_s, checked, recorded_names, grade_map)
            if writing is not None:
                written.append(writing.result())
                write_manifest(out_dir, "running", written, rows, last_t, 1, step_s)
            writing = io.submit(write_chunk, out_dir, chunk_index(path.name), replayed)
            differing |= differ
            rows += table.num_rows
            last_t = float(pc.max(table["t_s"]).as_py()) if table.num_rows else last_t
        if writing is not None:
            written.append(writing.result())
            write_manifest(out_dir, "running", written, rows, last_t, 1, step_s)
    return written, rows, last_t, differing


def replay_run(run_dir: str | Path, variants: list[VariantSpec] | None = None,
               out_dir: str | Path | None = None, grade_map: str | Path | None = None) -> ReplayOutcome:
    """Re-run estimator variants on a recorded run's sensor frames into a run-shaped directory.

    Parameters
    ----------
    run_dir : path
        A run directory recorded with ``record_every = 1``.
    variants : list of VariantSpec, optional
        Variants to run (validated); default the run's own.
    out_dir : path, optional
        Where to write (module docstring); default :func:`default_out_dir`
        (with ``grade_map``: ``RUN_DIR/replay-<key>``, the key of the variants and the map).
    grade_map : path, optional
        A ``grade_map.parquet`` whose slope under each recorded truck position
        the frames carry (as ``[estimation] grade_map`` does in a run); it
        enters the replay's key with its SHA-256, and no variant is checked
        against the recording (the recorded frames had another map or none).

    Raises
    ------
    FileNotFoundError
        ``run_dir`` is not a run directory.
    LogError
        The run was recorded with ``record_every`` > 1, or ``out_dir`` is the run directory.
    """
    run_dir = Path(run_dir)
    meta = read_experiment(run_dir)
    every = meta["run"]["record_every"]
    if every != 1:
        raise LogError(f"{run_dir}: experiment.json: [run] record_every = {every}: only one step in {every} "
                       "was recorded; replaying needs every step (record_every = 1)")
    recorded = recorded_variants(meta)
    if variants is None:  # the run's own: their kinds must resolve here too (plugins from this directory)
        validate_variants(recorded, f"{run_dir / EXPERIMENT_FILE}: estimators")
    variants = list(variants) if variants is not None else recorded
    key = variants_key(variants)
    trucks = read_trucks(run_dir)
    replay_map = _replay_map(run_dir, grade_map, trucks) if grade_map is not None else None
    if replay_map is not None:
        digest = hashlib.sha256(Path(grade_map).read_bytes()).hexdigest()
        key = hashlib.sha256(f"{key} {digest}".encode()).hexdigest()[:10]
    out_dir = Path(out_dir) if out_dir is not None else run_dir / replay_dir_name(key)
    if out_dir.resolve() == run_dir.resolve():
        raise LogError(f"--out {out_dir}: is the run directory being replayed; give another directory")
    run_id = f"{meta['run_id']}-replay-{key}"
    stepper, code_of = run_stepper(meta, trucks, variants)
    checked = checked_variants(variants, recorded) if replay_map is None else []
    source = {"run_dir": str(run_dir), "run_id": meta["run_id"], "variants_key": key,
              **({"grade_map": str(Path(grade_map).resolve())} if replay_map is not None else {})}
    step_s = meta["run"]["step_s"]
    _start_out_dir(run_dir, out_dir, {**meta, "run_id": run_id, "replay": source,
                                      "estimators": [dataclasses.asdict(v.resolved()) for v in variants]})

    t0 = time.perf_counter()
    written, rows, last_t, differing = _replay_chunks(run_dir, stepper, out_dir, code_of, step_s, checked,
                                                      {v.name for v in recorded}, replay_map)
    wall_s = time.perf_counter() - t0
    for stale in (out_dir / STEPS_DIR).glob(CHUNK_GLOB):
        if stale.name not in written:  # from an earlier, longer replay into the same directory
            stale.unlink()
    status = read_manifest(run_dir)["status"]
    outcome = ReplayOutcome(out_dir, run_id, rows, wall_s, checked, [c for c in stepper.columns if c in differing])
    write_manifest(out_dir, status, written, rows, last_t, 1, step_s)
    write_run_record(out_dir, {
        **read_run_record(run_dir), "run_id": run_id, "status": status,
        "replay": {**source, "truck_steps": rows, "wall_s": round(wall_s, 3),
                   "truck_steps_per_s": round(outcome.truck_steps_per_s, 1),
                   "checked_variants": checked, "differing_columns": outcome.differing},
    })
    write_summary(out_dir, summarize_run(out_dir))
    return outcome
