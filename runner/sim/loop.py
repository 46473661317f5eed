"""The fleet loop: SUMO → plant → sensors → faults → every estimator → recorder.

One step of :func:`simulate` does, for every truck on the road at once::

    libsumo.simulationStep()                 # SUMO moves the trucks
    arrivals free slots, departures take fresh ones (all components reset)
    reading = FleetReader.read()             # speed, slope, heading, 3-D position, edge
    plant.step(SUMO's speed) / sync_speed    # torque, gear, brake that produce it
    FleetReader.write_speed_bounds(...)      # the most the truck can reach next step
    lateral.yaw_rate → plant.step (with the lateral terms) → sensors.read → faults.apply → Frame
    bank.step(frame)                         # every estimator variant on the same frame
    recorder.add(...)                        # truth, readings, estimates

SUMO's car-following is the driver and the plant is the truck: the plant caps
SUMO's next speed at what the truck can reach (``setMaxSpeed``: full load in the
engaged gear, zero traction in a shift), SUMO chooses under the cap, and the
plant finds the torque, gear and brake force that produce it.  Only as a shift
starts can SUMO be ahead: :meth:`runner.truck.plant.TruckPlant.sync_speed` then
adopts SUMO's speed (counted as ``plant_speed_corrections`` in ``run.json``).

Krauss ``sigma`` is switched off as a truck departs (dawdling is ±0.5 m/s²
speed jitter, which the plant would turn into torque noise).  Ctrl-C or
SIGTERM: the loop finishes the step, writes the buffered rows as a last
chunk and marks the manifest ``interrupted`` at the time it reached.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import libsumo
import numpy as np
from tqdm import tqdm

from estimators.bank import EstimatorBank
from estimators.frame import VehicleParams
from runner.experiment.schema import Experiment
from runner.sim.checkpoints import resume_loop, save_checkpoint
from runner.sim.recorder import ChunkedRecorder
from runner.sim.slots import SlotTable
from runner.sim.grade_lookup import GradeMapLookup
from runner.sim.step_record import record_values, recorded_columns
from runner.sim.sumo_io import FleetReader, SumoTrouble, close_simulation, start_simulation
from runner.truck.driver import DriverModel
from runner.truck.faults import FaultInjector
from runner.truck.lateral import LateralModel
from runner.truck.plant import TruckPlant
from runner.truck.sensors import SensorSuite
from runner.truck.vehicle import nominal_vehicle
from sumo_net.fleet import FleetEntry, trip_vehicle_id


@dataclass
class LoopOutcome:
    """What a finished (or stopped) loop reports."""

    steps_done: int
    last_t_s: float
    interrupted: str | None
    wall_s: float
    truck_steps: int
    plant_speed_corrections: int
    trouble: SumoTrouble
    removed_early: set[str] = field(default_factory=set)
    not_departed: int = 0


@contextmanager
def stop_on_signals() -> Iterator[dict]:
    """Turn SIGINT and SIGTERM into a flag the loop checks once per step.

    Only the main thread may set signal handlers; in another thread (a Dask
    worker's task) the flag stays unset and signals keep their handlers.
    """
    state: dict = {"signal": None}
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def handler(signum, _frame):
        state["signal"] = signal.Signals(signum).name

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield state
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


class FleetComponents:
    """Plant, lateral model, sensors, faults and estimators over one slot axis.

    Parameters
    ----------
    capacity : int
        Slots.
    sensors : SensorSuite
    faults : FaultInjector
    bank : EstimatorBank
        Not yet bound; bound here to the fleet's :class:`VehicleParams`.
    driver : DriverModel
        The drivers' excitation of the desired speed.
    """

    def __init__(self, capacity: int, sensors: SensorSuite, faults: FaultInjector, bank: EstimatorBank,
                 driver: DriverModel):
        self.lateral = LateralModel(capacity)
        self.plant = TruckPlant(capacity, lateral=self.lateral)
        self.sensors = sensors
        self.faults = faults
        self.driver = driver
        self.vehicle = VehicleParams.empty(capacity)
        self.bank = bank.bind(self.vehicle)
        self.max_speed_mps = np.full(capacity, np.inf)
        self.max_accel_mps2 = np.full(capacity, np.inf)
        self.speed_factor = np.ones(capacity)
        self.speed_cap_sent_mps = np.full(capacity, np.nan)

    def speed_cap(self, dt: float, slope_rad: np.ndarray, yaw_rate_radps: np.ndarray,
                  speed_limit_mps: np.ndarray, speed_factor: np.ndarray) -> np.ndarray:
        """The maximum speed to give SUMO for the next step.

        The plant's reachable speed where it can limit SUMO's driver: below
        both v + a_max·Δt (SUMO's own acceleration limit, vType ``accel``) and
        the edge's speed limit times the truck's speed factor (the most the
        driver wants here; a vClass limit can only be lower).  Elsewhere the
        vType's maximum speed, which changes nothing in SUMO but lets the
        runner skip the ``setMaxSpeed`` call while the cap stays the same.
        """
        bound = self.plant.speed_bound(dt, slope_rad, yaw_rate_radps)
        wanted = np.minimum(self.plant.speed_mps_ + self.max_accel_mps2 * dt, speed_limit_mps * speed_factor)
        return np.where(bound < wanted, np.minimum(bound, self.max_speed_mps), self.max_speed_mps)

    def admit(self, slots: np.ndarray, entries: list[FleetEntry], speed_mps: np.ndarray,
              continuing: np.ndarray) -> None:
        """Fresh state for new trips in ``slots``; the estimators keep what they learnt of a ``continuing`` truck."""
        trucks = [e.truck for e in entries]
        loads = np.array([e.load_kg for e in entries])
        ids = [e.truck_id for e in entries]
        self.plant.assign(slots, trucks, loads, speed_mps)
        self.lateral.assign(slots, trucks, loads)
        self.sensors.assign(slots, ids, trucks, [e.trip for e in entries])
        self.faults.assign(slots, ids)
        self.driver.assign(slots)
        for slot, entry in zip(slots, entries):
            self.vehicle.assign(np.array([slot]), **nominal_vehicle(entry.truck, entry.load_kg))
        self.speed_cap_sent_mps[slots] = np.nan
        self.bank.reset(slots[~continuing])
        self.bank.start_trip(slots[continuing])


class FleetLoop:
    """The per-step pipeline over one slot axis, bound to a running libsumo simulation.

    Parameters
    ----------
    experiment : Experiment
        Run, sensor, fault and estimator settings.
    fleet : dict of str to FleetEntry
        The trucks of the route file, by SUMO vehicle id.
    run_dir : Path
        Where the recorder writes ``steps/`` and ``manifest.json``.

    Attributes
    ----------
    slots : SlotTable
    reader : FleetReader
    components : FleetComponents
    recorder : ChunkedRecorder
    trouble : SumoTrouble
    removed_early : set of str
        Trucks SUMO removed before the last edge of their route.
    plant_speed_corrections : int
        Truck-steps where the plant adopted SUMO's speed.
    truck_steps : int
    """

    def __init__(self, experiment: Experiment, fleet: dict[str, FleetEntry], run_dir: Path):
        cfg = experiment.run
        self.step_s = cfg.step_s
        self.fleet = fleet
        truck_ids = sorted({e.truck_id for e in fleet.values()})
        self.slots = SlotTable(cfg.capacity or len(truck_ids))
        self.reader = FleetReader(self.slots, cfg.sumo_energy)
        faults = FaultInjector(experiment.faults, self.slots.capacity, experiment.seed)
        self.components = FleetComponents(
            self.slots.capacity,
            SensorSuite(self.slots.capacity, experiment.sensors, experiment.seed),
            faults,
            EstimatorBank(experiment.estimators, experiment.frame_signals),
            DriverModel(self.slots.capacity, experiment.driver),
        )
        code = {truck: k for k, truck in enumerate(truck_ids)}
        self._truck_code = {vid: code[e.truck_id] for vid, e in fleet.items()}
        self._next_trip = {trip_vehicle_id(e.truck_id, e.trip - 1): e.vehicle_id for e in fleet.values() if e.trip}
        self.turnaround_s = experiment.fleet.turnaround_s
        self.recorder = ChunkedRecorder(
            run_dir,
            recorded_columns(self.components.bank, [spec.label for spec in faults.specs], cfg.sumo_energy),
            self.slots.capacity,
            self.step_s,
            cfg.record_every,
            cfg.rows_per_chunk,
            truck_ids,
            self.reader.edge_names,
        )
        grade_map = experiment.estimation.grade_map
        self.grade_map = GradeMapLookup.read(grade_map) if grade_map else None
        self._half_length_m = np.zeros(self.slots.capacity)
        self._codes = np.zeros(self.slots.capacity, dtype=np.int32)
        self._trips = np.zeros(self.slots.capacity, dtype=np.int16)
        self._final_edge: dict[str, str] = {}
        self.departed = 0
        self.trouble = SumoTrouble()
        self.removed_early: set[str] = set()
        self.plant_speed_corrections = 0
        self.truck_steps = 0
        self.checkpoints = cfg.checkpoint
        self.checkpoint_every_s = cfg.checkpoint_every_s
        self._last_checkpoint = time.monotonic()  # wall clock of the last checkpoint (or the start)

    def admit(self, vehicle_ids: list[str]) -> None:
        """Give trips that just entered the network their truck's parked slot or a fresh one, and fresh state."""
        vehicle = libsumo.vehicle
        owners = [self.fleet[v].truck_id for v in vehicle_ids]
        continuing = np.array([self.slots.parked(owner) for owner in owners], dtype=bool)
        new = self.slots.admit(vehicle_ids, owners)
        self._codes[new] = [self._truck_code[v] for v in vehicle_ids]
        self._trips[new] = [self.fleet[v].trip for v in vehicle_ids]
        self._half_length_m[new] = [self.fleet[v].truck.length_m / 2.0 for v in vehicle_ids]
        self._final_edge.update({v: vehicle.getRoute(v)[-1] for v in vehicle_ids})
        for vid in vehicle_ids:
            vehicle.setImperfection(vid, 0.0)  # see module docstring
        c = self.components
        c.max_speed_mps[new] = [vehicle.getMaxSpeed(v) for v in vehicle_ids]
        c.max_accel_mps2[new] = [vehicle.getAccel(v) for v in vehicle_ids]
        c.speed_factor[new] = [vehicle.getSpeedFactor(v) for v in vehicle_ids]
        c.admit(new, [self.fleet[v] for v in vehicle_ids], np.array([vehicle.getSpeed(v) for v in vehicle_ids]),
                continuing)
        self.departed += sum(self.fleet[v].trip == 0 for v in vehicle_ids)

    def _arrivals_and_departures(self) -> None:
        sim = libsumo.simulation
        arrived = [v for v in sim.getArrivedIDList() if v in self.slots]
        names, codes = self.reader.edge_names, self.reader.reading.edge_code
        for vid in arrived:
            if names[codes[self.slots.slot(vid)]] != self._final_edge.pop(vid):
                self.removed_early.add(vid)
        continuing = {vid: self.fleet[vid].truck_id for vid in arrived if vid in self._next_trip}
        self.slots.release(arrived, continuing)
        for vid in continuing:
            self.schedule_next_trip(vid, sim.getTime())
        departed = [v for v in sim.getDepartedIDList() if v in self.fleet]
        if departed:
            self.admit(departed)

    def schedule_next_trip(self, vehicle_id: str, now_s: float) -> None:
        """Insert the next trip of ``vehicle_id``'s truck into SUMO, ``turnaround_s`` after ``now_s``."""
        nxt = self.fleet[self._next_trip[vehicle_id]]
        libsumo.vehicle.add(nxt.vehicle_id, nxt.route, typeID=f"vt_{nxt.vehicle_id}",
                            depart=f"{now_s + self.turnaround_s:.2f}", departLane="best", departSpeed="max")

    def step(self, step_index: int) -> dict[str, dict[str, np.ndarray]]:
        """Advance SUMO by one step and push every truck through the pipeline; the step's estimates.

        The estimates are variant -> output -> (capacity,) array (:meth:`estimators.bank.EstimatorBank.step`).
        """
        c, dt = self.components, self.step_s
        libsumo.simulationStep()
        t = libsumo.simulation.getTime()
        self.trouble.collect()
        self._arrivals_and_departures()
        active = self.slots.active
        reading = self.reader.read()
        yaw_rate = c.lateral.yaw_rate(dt, active, reading.angle_deg)
        plant, lateral = c.plant.step(dt, active, reading.speed_mps, reading.slope_rad, yaw_rate)
        self.plant_speed_corrections += c.plant.sync_speed(active, reading.speed_mps)
        factor = c.speed_factor
        if c.driver.excitation.enabled:
            factor = factor * c.driver.step(dt, active, c.sensors.key_, c.sensors.sample_)
            self.reader.write_speed_factors(factor)
        cap = c.speed_cap(dt, reading.slope_rad, yaw_rate, self.reader.speed_limit_mps(), factor)
        self.reader.write_speed_bounds(cap, cap != c.speed_cap_sent_mps)
        np.copyto(c.speed_cap_sent_mps, cap, where=active)
        frame = c.sensors.read(t, dt, active, plant, lateral, reading.slope_rad, reading.position_m[:, 2])
        if self.grade_map is not None:
            frame.map_grade_rad, frame.map_grade_std_rad = self.grade_map.read_slopes(
                active, reading.edge_code, self.reader.edge_names, reading.lane_pos_m, self._half_length_m)
        fault_flags = c.faults.apply(t, frame)
        estimates = c.bank.step(frame)
        self.truck_steps += len(self.slots)
        if self.recorder.wants(step_index):
            values = record_values(reading, self._trips, plant, lateral, frame, fault_flags, estimates,
                                   self.reader.sumo_energy)
            chunk_done = self.recorder.add(t, active, self._codes, reading.edge_code, values)
            if chunk_done and self.checkpoints and time.monotonic() - self._last_checkpoint >= self.checkpoint_every_s:
                self.checkpoint(step_index)
        return estimates

    def restart_checkpoint_clock(self) -> None:
        """Count ``checkpoint_every_s`` from now (after resuming in a new process)."""
        self._last_checkpoint = time.monotonic()

    def checkpoint(self, step_index: int) -> None:
        """Save SUMO's state and this loop's (:func:`runner.sim.checkpoints.save_checkpoint`) after step ``step_index``.

        Called right after a chunk was handed to the writer, at most every
        ``[run] checkpoint_every_s`` of wall-clock time, and when the run is
        stopped by a signal.
        """
        save_checkpoint(self, step_index)
        self._last_checkpoint = time.monotonic()


def simulate(
    experiment: Experiment,
    sumocfg: Path,
    fleet: dict[str, FleetEntry],
    run_dir: Path,
    progress: bool = True,
    resume: bool = False,
    on_step: Callable[[FleetLoop, dict], None] | None = None,
) -> LoopOutcome:
    """Drive the scenario for the experiment's duration (or until every truck has arrived).

    Parameters
    ----------
    experiment : Experiment
    sumocfg : Path
        The scenario's SUMO configuration.
    fleet : dict of str to FleetEntry
        The trucks of the route file, by SUMO vehicle id.
    run_dir : Path
        Where the recorder writes.
    progress : bool
        Show a progress bar (simulated time, trucks on the road) on stderr.
    resume : bool
        Continue from the run's latest checkpoint (:func:`runner.sim.checkpoints.resume_loop`)
        instead of starting over; the result equals an uninterrupted run.
    on_step : callable, optional
        ``on_step(loop, estimates)`` after every step, with the step's
        estimates (:meth:`FleetLoop.step`): a hook for checks on the live state
        (:mod:`runner.bench.soak`); it must not change either.

    Returns
    -------
    LoopOutcome
    """
    cfg = experiment.run
    if resume:
        loop, first = resume_loop(experiment, sumocfg, run_dir)
    else:
        loop, first = FleetLoop(experiment, fleet, run_dir), 0
        start_simulation(sumocfg, cfg.step_s, experiment.seed, cfg.sumo_options)
    step = first - 1
    interrupted = None
    status = "failed"  # until the loop ends normally or by a signal
    t0 = time.perf_counter()
    bar = tqdm(total=cfg.n_steps, initial=first, unit="step", disable=not progress, mininterval=0.5,
               dynamic_ncols=True)
    try:
        with stop_on_signals() as stop:
            for step in range(first, cfg.n_steps):
                estimates = loop.step(step)
                if on_step is not None:
                    on_step(loop, estimates)
                if step % 50 == 0:
                    bar.set_postfix_str(f"t={(step + 1) * cfg.step_s:.0f}s trucks={len(loop.slots)}", refresh=False)
                    bar.update(step + 1 - bar.n)
                if stop["signal"]:
                    interrupted = stop["signal"]
                    break
                if not len(loop.slots) and libsumo.simulation.getMinExpectedNumber() == 0:
                    break
        status = "interrupted" if interrupted else "complete"
    finally:
        bar.close()
        if status == "interrupted" and loop.checkpoints:
            loop.recorder.flush(status)
            loop.checkpoint(step)
        close_simulation()
        loop.recorder.close(status=status)
    return LoopOutcome(
        steps_done=step + 1,
        last_t_s=(step + 1) * cfg.step_s,
        interrupted=interrupted,
        wall_s=time.perf_counter() - t0,
        truck_steps=loop.truck_steps,
        plant_speed_corrections=loop.plant_speed_corrections,
        trouble=loop.trouble,
        removed_early=loop.removed_early,
        not_departed=sum(e.trip == 0 for e in fleet.values()) - loop.departed,
    )
