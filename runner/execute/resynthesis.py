"""Sensor frames of a recorded run re-synthesized from its truth with any sensor configuration, without SUMO.

The sensor model (:class:`runner.truck.sensors.SensorSuite`) and the fault
injector (:class:`runner.truck.faults.FaultInjector`) depend on the truth of
a step, the experiment seed, the truck's and trip's keys and the truck's own
sample count only.  A run recorded at every step (``record_every = 1``)
holds that truth at full rate: the plant's (``true.<plant field>``), the
lateral model's (``true.<lateral field>``), SUMO's slope ``true.slope_rad`` and
the altitude ``z_m``.  :func:`read_truth` reads it once and lays the rows
out trip by trip, each trip's in time order (a trip's sample index is its
rank there); :func:`synthesize` then gives every trip a slot of its own,
draws its sensor and fault constants as the runner's admission does, and
reads its sensors and faults over the whole trip at once
(:meth:`~runner.truck.sensors.SensorSuite.read_rows`,
:meth:`~runner.truck.faults.FaultInjector.apply_rows`), any number of
times with other sensor configurations.  With the run's own ``[sensors]``
and ``[[faults]]`` every re-synthesized signal equals the recorded
``sensor.*`` column bit for bit.

State fields the recorder does not write (the axle loads of the lateral
state) are NaN: the sensor model reads none of them.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from analysis.rundir import (
    SCENARIO_DIR, TRIP_COLUMN, chunk_paths, read_experiment, read_trucks, step_columns, time_order, true_column,
)
from estimators.frame import FLAGS, SIGNALS
from runner.execute.replay import trip_codes
from runner.logs.frames import LogError
from runner.sim.step_record import LATERAL_TRUTH, PLANT_TRUTH
from runner.truck.faults import FaultInjector, FaultSpec
from runner.truck.lateral import LateralState
from runner.truck.plant import PlantState
from runner.truck.sensor_config import SensorConfig
from runner.truck.sensors import SensorSuite
from sumo_net.fleet import FleetEntry, read_fleet

#: Truth columns the re-synthesis reads: the plant's and the lateral model's recorded fields, slope, altitude.
TRUTH_COLUMNS = (
    *(true_column(name) for name in (*PLANT_TRUTH, "gear", "shifting", "brake")),
    *(true_column(name) for name in LATERAL_TRUTH),
    true_column("slope_rad"), "z_m",
)
#: Key columns of every step row.
KEY_COLUMNS = ("t_s", "truck_id", "slot", TRIP_COLUMN)


@dataclass(frozen=True)
class SensorSetup:
    """What synthesizes a run's frames: its sensor configuration, faults and seed."""

    sensors: SensorConfig
    faults: tuple[FaultSpec, ...]
    seed: int


def recorded_setup(run_dir: Path) -> SensorSetup:
    """The ``[sensors]``, ``[[faults]]`` and seed of a run's ``experiment.json``."""
    meta = read_experiment(run_dir)
    faults = tuple(FaultSpec(**{**spec, "times_s": tuple(spec["times_s"]), "truck_ids": tuple(spec["truck_ids"])})
                   for spec in meta["faults"])
    return SensorSetup(SensorConfig(**meta["sensors"]), faults, int(meta["seed"]))


def check_resynthesizable(run_dir: Path) -> None:
    """Raise :class:`LogError` unless the run was recorded at every step with the truth re-synthesis reads.

    The message names the run's ``experiment.json`` key, the missing columns or the missing route file.
    """
    meta = read_experiment(run_dir)
    every = meta["run"]["record_every"]
    if every != 1:
        raise LogError(f"{run_dir}: experiment.json: [run] record_every = {every}: only one step in {every} was "
                       "recorded; re-synthesizing the sensors needs every step (record_every = 1)")
    recorded = set(step_columns(run_dir))
    missing = [c for c in (*KEY_COLUMNS, *TRUTH_COLUMNS) if c not in recorded and c != TRIP_COLUMN]
    if missing:
        raise LogError(f"{run_dir}: the step record lacks the truth re-synthesizing the sensors needs: "
                       f"{', '.join(missing)} (recorded by an older massgrade; run it again)")
    if not _route_files(run_dir):
        raise LogError(f"{run_dir / SCENARIO_DIR}: no route file (*.rou.xml): the trucks' classes are unknown")


def _route_files(run_dir: Path) -> list[Path]:
    """The scenario's route files (the trips' truck classes)."""
    return sorted((run_dir / SCENARIO_DIR).glob("*.rou.xml"))


def _row_state(cls, truth: dict[str, np.ndarray], order: np.ndarray):
    """A ``cls`` (PlantState or LateralState) of the rows ``order`` of the recorded truth (NaN where unrecorded)."""
    values = {}
    for f in fields(cls):
        column = truth.get(true_column(f.name))
        if column is not None:
            values[f.name] = column[order]
        elif f.name in ("shifting", "brake"):
            values[f.name] = np.zeros(len(order), dtype=bool)
        elif f.name == "gear":
            values[f.name] = np.zeros(len(order), dtype=np.int8)
        else:
            values[f.name] = np.full(len(order), np.nan)
    return cls(**values)


@dataclass(frozen=True)
class RecordedTruth:
    """A run's recorded truth, read once for any number of re-syntheses.

    Attributes
    ----------
    tables : list of pyarrow.Table
        Per recorded chunk, its key and truth columns (:data:`KEY_COLUMNS`, :data:`TRUTH_COLUMNS`), rows
        in time order (:func:`analysis.rundir.time_order`).
    codes : ndarray of int (R,)
        The trip code (row of the run's truck table) of every row of the chunks, concatenated.
    order : ndarray of int (R,)
        Those rows trip by trip, each trip's in time order; the attributes below are of the rows in
        this order.
    sample : ndarray of uint64 (R,)
        The row's sample index in its trip (0, 1, …).
    t_s : ndarray (R,)
        Their times, s.
    plant : PlantState
    lateral : LateralState
    slope_rad, altitude_m : ndarray (R,)
        Their truth.
    entries : list of FleetEntry
        Per trip code, its truck, class and trip number (the scenario's route file).
    step_s : float
    """

    tables: list[pa.Table]
    codes: np.ndarray
    order: np.ndarray
    sample: np.ndarray
    t_s: np.ndarray
    plant: PlantState
    lateral: LateralState
    slope_rad: np.ndarray
    altitude_m: np.ndarray
    entries: list[FleetEntry]
    step_s: float


def read_truth(run_dir: str | Path) -> RecordedTruth:
    """The recorded truth of a run (:class:`RecordedTruth`).

    Raises
    ------
    LogError
        The run cannot be re-synthesized (:func:`check_resynthesizable`).
    """
    run_dir = Path(run_dir)
    check_resynthesizable(run_dir)
    meta = read_experiment(run_dir)
    trucks = read_trucks(run_dir)
    fleet = read_fleet(_route_files(run_dir)[0])
    vehicle_ids = trucks["vehicle_id"].astype(str).tolist()
    code_of = {v: k for k, v in enumerate(vehicle_ids)}
    recorded = set(step_columns(run_dir))
    columns = [c for c in (*KEY_COLUMNS, *TRUTH_COLUMNS) if c in recorded]
    tables = []
    for path in chunk_paths(run_dir):
        table = pq.read_table(path, columns=columns)
        tables.append(table.take(pa.array(time_order(table["t_s"].to_numpy(), table["slot"].to_numpy()))))
    codes = np.concatenate([trip_codes(table, code_of) for table in tables])
    order = np.argsort(codes, kind="stable")
    code = codes[order]
    first = np.flatnonzero(np.r_[True, code[1:] != code[:-1]])
    sample = (np.arange(len(code)) - np.repeat(first, np.diff(np.r_[first, len(code)]))).astype(np.uint64)
    truth = {c: np.concatenate([table[c].to_numpy() for table in tables]) for c in TRUTH_COLUMNS}
    t_s = np.concatenate([table["t_s"].to_numpy() for table in tables])
    return RecordedTruth(tables, codes, order, sample, t_s[order], _row_state(PlantState, truth, order),
                         _row_state(LateralState, truth, order), truth[true_column("slope_rad")][order],
                         truth["z_m"][order], [fleet[v] for v in vehicle_ids], meta["run"]["step_s"])


def synthesize(truth: RecordedTruth, setup: SensorSetup) -> dict[str, np.ndarray]:
    """The frame signals (SIGNALS and FLAGS) of every row of ``truth.tables``, concatenated, with ``setup``.

    Each trip takes a slot of its own; its sensor and fault constants are drawn for it as the
    runner's admission draws them, and the sensors and faults read the whole trip at once
    (:meth:`SensorSuite.read_rows`, :meth:`FaultInjector.apply_rows`).
    """
    n_trips = len(truth.entries)
    trips = np.arange(n_trips)
    ids = [e.truck_id for e in truth.entries]
    sensors = SensorSuite(n_trips, setup.sensors, setup.seed)
    sensors.assign(trips, ids, [e.truck for e in truth.entries], [e.trip for e in truth.entries])
    faults = FaultInjector(list(setup.faults), n_trips, setup.seed)
    faults.assign(trips, ids)
    code = truth.codes[truth.order]
    signals = sensors.read_rows(truth.step_s, code, truth.sample, truth.plant, truth.lateral, truth.slope_rad,
                                truth.altitude_m)
    faults.apply_rows(truth.step_s, truth.t_s, code, truth.sample, signals)
    out = {}
    for name in SIGNALS + FLAGS:
        values = signals.get(name)
        column = np.empty(len(truth.order), dtype=bool if name in FLAGS else np.float64)
        if values is None:
            column[:] = np.nan
        else:
            column[truth.order] = values
        out[name] = column
    return out


@dataclass(frozen=True)
class SynthesizedChunk:
    """One recorded chunk's key and truth columns (:data:`KEY_COLUMNS`, :data:`TRUTH_COLUMNS`), its rows'
    trip codes (rows of the run's truck table) and its re-synthesized frame signals (one array per row)."""

    table: pa.Table
    codes: np.ndarray
    signals: dict[str, np.ndarray]


def synthesize_chunks(run_dir: str | Path | RecordedTruth,
                      setup: SensorSetup | None = None) -> Iterator[SynthesizedChunk]:
    """The run's chunks, in order, with their frames re-synthesized with ``setup`` (default the run's own).

    ``run_dir`` may be the run's truth already read (:func:`read_truth`), which then needs ``setup``.

    Raises
    ------
    LogError
        The run cannot be re-synthesized (:func:`check_resynthesizable`).
    """
    truth = run_dir if isinstance(run_dir, RecordedTruth) else read_truth(run_dir)
    signals = synthesize(truth, setup or recorded_setup(Path(run_dir)))
    start = 0
    for table in truth.tables:
        end = start + len(table)
        yield SynthesizedChunk(table, truth.codes[start:end],
                               {name: values[start:end] for name, values in signals.items()})
        start = end
