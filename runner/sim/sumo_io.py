"""Everything the runner says to and hears from SUMO, through libsumo.

libsumo allows one simulation per process: :func:`start_simulation` closes
any running one first.  Per-vehicle getters are the fastest way to read a
fleet in libsumo 1.28 (≈ 1.8 µs per truck for the seven values read here,
against ≈ 5.9 µs with subscriptions; measured with ``make bench``), so
:class:`FleetReader` calls them in list comprehensions and scatters the
results into fixed slot arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import libsumo
import numpy as np

from runner.truck.energy import wheel_power_from_sumo_W
from runner.sim.slots import SlotTable


def start_simulation(sumocfg: Path, step_s: float, seed: int, extra: tuple[str, ...] = ()) -> None:
    """Start SUMO on a scenario's ``.sumocfg`` (closing any running simulation).

    Parameters
    ----------
    sumocfg : Path
        The scenario's configuration; its net and route files are resolved
        relative to it by SUMO.
    step_s : float
        Simulation step length, s.
    seed : int
        SUMO's random seed (departure lanes, driver imperfection).
    extra : tuple of str
        Further SUMO command-line options.
    """
    if not Path(sumocfg).is_file():
        raise FileNotFoundError(f"SUMO configuration not found: {sumocfg}")
    try:
        libsumo.close()
    except libsumo.TraCIException:
        pass
    libsumo.start(
        [
            "sumo",
            "-c", str(sumocfg),
            "--step-length", repr(step_s),
            "--seed", str(seed),
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
            "--collision.action", "warn",
            "--save-state.rng", "true",  # checkpoints keep SUMO's random streams
            "--save-state.precision", "17",  # and its positions and speeds exactly
            *extra,
        ]
    )


def close_simulation() -> None:
    """Close the running simulation, if any."""
    try:
        libsumo.close()
    except libsumo.TraCIException:
        pass


@dataclass
class FleetReading:
    """SUMO's view of every slot at one step (stale values in inactive slots).

    Attributes
    ----------
    speed_mps, accel_mps2 : ndarray
        Speed and acceleration as SUMO reports them.
    slope_rad : ndarray
        Road slope under the vehicle, rad: SUMO 1.28's ``getSlope`` is the
        slope of the chord from the vehicle's back to its front (degrees),
        which is also what pitches its body and its accelerometer.
    angle_deg : ndarray
        Heading as SUMO reports it: degrees clockwise from north.
    position_m : ndarray, shape (N, 3)
        x, y, z of the vehicle's front, m.
    lane_pos_m : ndarray
        Distance of the front along the current lane, m.
    edge_code : ndarray of int
        Index of the current edge in :attr:`FleetReader.edge_names`.
    sumo_wheel_power_W : ndarray
        Wheel power of SUMO's energy model (``getElectricityConsumption`` ×
        3600, see :mod:`runner.truck.energy`); read only when the reader was asked to.
    """

    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    slope_rad: np.ndarray
    angle_deg: np.ndarray
    position_m: np.ndarray
    lane_pos_m: np.ndarray
    edge_code: np.ndarray
    sumo_wheel_power_W: np.ndarray

    @classmethod
    def empty(cls, n_slots: int) -> FleetReading:
        z = lambda: np.zeros(n_slots)  # noqa: E731
        return cls(z(), z(), z(), z(), np.zeros((n_slots, 3)), z(), np.zeros(n_slots, dtype=np.int32), z())


@dataclass
class SumoTrouble:
    """Counts of SUMO events a run reports instead of crashing on them, per vehicle id."""

    teleports: dict[str, int] = field(default_factory=dict)
    emergency_stops: dict[str, int] = field(default_factory=dict)
    collisions: dict[str, int] = field(default_factory=dict)

    def collect(self) -> None:
        """Add this step's events."""
        sim = libsumo.simulation
        for counts, ids in (
            (self.teleports, sim.getStartingTeleportIDList()),
            (self.emergency_stops, sim.getEmergencyStoppingVehiclesIDList()),
            (self.collisions, sim.getCollidingVehiclesIDList()),
        ):
            for vid in ids:
                counts[vid] = counts.get(vid, 0) + 1

    def totals(self) -> dict[str, int]:
        return {
            "teleports": sum(self.teleports.values()),
            "emergency_stops": sum(self.emergency_stops.values()),
            "collisions": sum(self.collisions.values()),
        }


class FleetReader:
    """Read the state of every active truck from libsumo into slot arrays.

    Parameters
    ----------
    slots : SlotTable
        Which vehicle is in which slot.
    sumo_energy : bool
        Also read SUMO's energy-model power of every truck.
    """

    def __init__(self, slots: SlotTable, sumo_energy: bool = False):
        self.slots = slots
        self.sumo_energy = sumo_energy
        self.reading = FleetReading.empty(slots.capacity)
        self.edge_names: list[str] = []
        self._edge_code: dict[str, int] = {}
        self._edge_speed: list[float] = []
        self.edge_speed_mps = np.zeros(0)

    def _code(self, edge: str) -> int:
        code = self._edge_code.get(edge)
        if code is None:
            code = self._edge_code[edge] = len(self.edge_names)
            self.edge_names.append(edge)
            self._edge_speed.append(libsumo.lane.getMaxSpeed(f"{edge}_0"))
        return code

    def speed_limit_mps(self) -> np.ndarray:
        """Speed limit of each slot's current edge (its first lane), m/s; one lookup per new edge."""
        if len(self._edge_speed) != self.edge_speed_mps.size:
            self.edge_speed_mps = np.array(self._edge_speed)
        return self.edge_speed_mps[self.reading.edge_code]

    def read(self) -> FleetReading:
        """Read all active trucks (one libsumo getter per value and truck)."""
        ids, at, r = self.slots.active_ids, self.slots.active_slots, self.reading
        if not ids:
            return r
        v = libsumo.vehicle
        r.speed_mps[at] = [v.getSpeed(i) for i in ids]
        r.accel_mps2[at] = [v.getAcceleration(i) for i in ids]
        r.slope_rad[at] = np.radians([v.getSlope(i) for i in ids])
        r.angle_deg[at] = [v.getAngle(i) for i in ids]
        r.position_m[at] = [v.getPosition3D(i) for i in ids]
        r.lane_pos_m[at] = [v.getLanePosition(i) for i in ids]
        code = self._code
        r.edge_code[at] = [code(v.getRoadID(i)) for i in ids]
        if self.sumo_energy:
            r.sumo_wheel_power_W[at] = wheel_power_from_sumo_W([v.getElectricityConsumption(i) for i in ids])
        return r

    def write_speed_bounds(self, bound_mps: np.ndarray, changed: np.ndarray) -> None:
        """Cap the speed of the active trucks whose cap ``changed`` (``vehicle.setMaxSpeed``).

        SUMO's car-following then picks the speed (leaders, junctions, speed
        limits ahead) under what the truck can reach.  ``setSpeed`` cannot be
        used for this: while it is in force ``getSpeedWithoutTraCI`` returns the
        commanded speed, not the driver's wish, and a truck driven that way
        never speeds up again (with Krauss dawdling it creeps to a stop).
        """
        set_max = libsumo.vehicle.setMaxSpeed
        ids, at = self.slots.active_ids, self.slots.active_slots
        for k in np.flatnonzero(changed[at]).tolist():
            bound = float(bound_mps[at[k]])
            set_max(ids[k], bound if math.isfinite(bound) else 0.0)

    def write_speed_factors(self, factor: np.ndarray) -> None:
        """Set the speed factor of every active truck (``vehicle.setSpeedFactor``): its desired speed
        is the lane's limit times this factor (the driver's excitation, :mod:`runner.truck.driver`)."""
        set_factor = libsumo.vehicle.setSpeedFactor
        ids, at = self.slots.active_ids, self.slots.active_slots
        for vid, value in zip(ids, factor[at].tolist()):
            set_factor(vid, value)
