"""Sensor frames of a recorded run re-synthesized from its truth with any sensor configuration, without SUMO.

The sensor model (:class:`runner.truck.sensors.SensorSuite`) and the fault
injector (:class:`runner.truck.faults.FaultInjector`) depend on the truth of
a step, the experiment seed, the truck's and trip's keys and the truck's own
sample count only.  A run recorded at every step (``record_every = 1``)
holds that truth at full rate: the plant's (``true.<plant field>``), the
lateral model's (``true.<lateral field>``), SUMO's slope ``true.slope_rad`` and
the altitude ``z_m``.  :class:`FrameSynthesizer` rebuilds, step by step, the
:class:`~runner.truck.plant.PlantState` and
:class:`~runner.truck.lateral.LateralState` of the recorded slots, assigns a
trip's sensor and fault constants where a new trip enters a slot (as the
runner's admission does) and reads the sensors and faults of that step.
With the run's own ``[sensors]`` and ``[[faults]]`` every re-synthesized
signal equals the recorded ``sensor.*`` column bit for bit.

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

    The message names the run's ``experiment.json`` key or the missing columns.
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


def _state(cls, table: dict[str, np.ndarray], n_slots: int, slots: np.ndarray):
    """A ``cls`` (PlantState or LateralState) over ``n_slots`` with the rows' recorded truth at ``slots``."""
    values = {}
    for f in fields(cls):
        column = table.get(true_column(f.name))
        if f.name in ("shifting", "brake"):
            full = np.zeros(n_slots, dtype=bool)
        elif f.name == "gear":
            full = np.zeros(n_slots, dtype=np.int8)
        else:
            full = np.full(n_slots, np.nan)
        if column is not None:
            full[slots] = column
        values[f.name] = full
    return cls(**values)


class FrameSynthesizer:
    """Sensors and faults over a run's slot axis, fed the recorded truth of its step rows.

    Parameters
    ----------
    capacity : int
        Slots of the run.
    fleet : dict of str to FleetEntry
        Every trip by its vehicle id (the scenario's route file).
    setup : SensorSetup
        The sensor configuration, faults and seed to synthesize with.

    Attributes
    ----------
    sensors : SensorSuite
    faults : FaultInjector
    """

    def __init__(self, capacity: int, fleet: dict[str, FleetEntry], setup: SensorSetup):
        self.fleet = fleet
        self.capacity = capacity
        self.sensors = SensorSuite(capacity, setup.sensors, setup.seed)
        self.faults = FaultInjector(list(setup.faults), capacity, setup.seed)
        self._owner = np.full(capacity, "", dtype=object)

    def _admit(self, slots: np.ndarray, vehicle_ids: list[str]) -> None:
        """Fresh sensor and fault constants for trips that just took ``slots``."""
        entries = [self.fleet[v] for v in vehicle_ids]
        ids = [e.truck_id for e in entries]
        self.sensors.assign(slots, ids, [e.truck for e in entries], [e.trip for e in entries])
        self.faults.assign(slots, ids)
        self._owner[slots] = vehicle_ids

    def step(self, t_s: float, dt_s: float, slots: np.ndarray, vehicle_ids: np.ndarray,
             truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """One step: the frame signals (SIGNALS and FLAGS) of the rows in ``slots``, in their order."""
        new = self._owner[slots] != vehicle_ids
        if new.any():
            self._admit(slots[new], list(vehicle_ids[new]))
        active = np.zeros(self.capacity, dtype=bool)
        active[slots] = True
        plant = _state(PlantState, truth, self.capacity, slots)
        lateral = _state(LateralState, truth, self.capacity, slots)
        slope = np.full(self.capacity, np.nan)
        slope[slots] = truth[true_column("slope_rad")]
        altitude = np.full(self.capacity, np.nan)
        altitude[slots] = truth["z_m"]
        frame = self.sensors.read(t_s, dt_s, active, plant, lateral, slope, altitude)
        self.faults.apply(t_s, frame)
        return {name: getattr(frame, name)[slots] for name in SIGNALS + FLAGS}


@dataclass(frozen=True)
class SynthesizedChunk:
    """One recorded chunk's key and truth columns (:data:`KEY_COLUMNS`, :data:`TRUTH_COLUMNS`) and its
    re-synthesized frame signals (one array per row)."""

    table: pa.Table
    signals: dict[str, np.ndarray]


def synthesize_chunks(run_dir: str | Path, setup: SensorSetup | None = None) -> Iterator[SynthesizedChunk]:
    """The run's chunks, in order, with their frames re-synthesized with ``setup`` (default the run's own).

    Raises
    ------
    LogError
        The run cannot be re-synthesized (:func:`check_resynthesizable`).
    """
    run_dir = Path(run_dir)
    check_resynthesizable(run_dir)
    meta = read_experiment(run_dir)
    setup = setup or recorded_setup(run_dir)
    routes = sorted((run_dir / SCENARIO_DIR).glob("*.rou.xml"))
    if not routes:
        raise LogError(f"{run_dir / SCENARIO_DIR}: no route file (*.rou.xml): the trucks' classes are unknown")
    trucks = read_trucks(run_dir)
    capacity = meta["run"]["capacity"] or trucks["truck_id"].nunique()
    synthesizer = FrameSynthesizer(capacity, read_fleet(routes[0]), setup)
    vehicle_of = np.asarray(trucks["vehicle_id"].astype(str), dtype=object)
    code_of = {v: k for k, v in enumerate(vehicle_of)}
    step_s = meta["run"]["step_s"]
    recorded = set(step_columns(run_dir))
    columns = [c for c in (*KEY_COLUMNS, *TRUTH_COLUMNS) if c in recorded]
    for path in chunk_paths(run_dir):
        table = pq.read_table(path, columns=columns)
        table = table.take(pa.array(time_order(table["t_s"].to_numpy(), table["slot"].to_numpy())))
        t_s, slots = table["t_s"].to_numpy(), table["slot"].to_numpy().astype(np.int64)
        vehicle_ids = vehicle_of[trip_codes(table, code_of)]
        truth = {c: table[c].to_numpy() for c in TRUTH_COLUMNS}
        out = {name: np.empty(len(t_s), dtype=bool if name in FLAGS else np.float64) for name in SIGNALS + FLAGS}
        starts = np.flatnonzero(np.r_[True, t_s[1:] != t_s[:-1]])
        for start, end in zip(starts, np.r_[starts[1:], len(t_s)]):
            rows = slice(start, end)
            step = synthesizer.step(float(t_s[start]), step_s, slots[rows], vehicle_ids[rows],
                                    {c: v[rows] for c, v in truth.items()})
            for name, values in step.items():
                out[name][rows] = values
        yield SynthesizedChunk(table, out)
