"""Sensor synthesis: the truth of plant and SUMO as a truck's own sensors report it.

:class:`SensorSuite` turns the plant's and the lateral model's truth into an
:class:`estimators.frame.Frame`, the only thing the estimators see.  Every
error level lives in a :class:`SensorConfig` (the experiment file's
``[sensors]`` table).  Defaults and ranges follow DESIGN.md:

=====================  ====================================================================
signal                 model (constants drawn at assign, per truck or per trip; noise fresh each sample)
=====================  ====================================================================
engine torque (CAN)    T_rep = q((1 + g)·T(t − τ) + σ_T·|T(t − τ)|·n, ρ_T·T_ref);
                       gain bias g ~ N(0, σ_g) clipped to ±g_max, latency τ by linear
                       interpolation of the true torque history, resolution ρ_T of the
                       reference (peak) torque T_ref
engine speed           q(n_e + σ_n·n, ρ_n)
gear ratio             nominal i_g of the engaged gear; **NaN while shifting** (traction is
                       interrupted, T·i_g no longer reaches the wheels)
wheel speed            q((1 + ε)·v_x + σ_v·n, ρ_v), ε ~ U(−ε_max, ε_max) (tyre radius);
                       NaN where (1 + ε)·v_x < v_min
accelerometer          a·cos θ + g·cos β·sin θ + b + σ_a·n with the specific force
                       a = v̇_x − v_y·r_z + g·sin β (:func:`vehicle_dynamics.specific_force`),
                       θ = θ_m + k_p·v̇_x: mounting misalignment θ_m ~ N(0, σ_m) (per truck) plus
                       chassis pitch k_p·v̇_x (class ``pitch_stiffness_rad_per_mps2``, nose up
                       under acceleration), bias b ~ N(0, σ_b) (per trip)
yaw rate               r_z + b_r + σ_r·n, b_r ~ U(−b_max, b_max) (per trip)
steering angle         δ + o_δ + σ_δ·n, o_δ ~ U(−o_max, o_max) (per truck)
lateral accelerometer  a_y + b_y + σ_y·n, a_y = v_x·r_z, b_y ~ N(0, σ_by) (per trip)
GNSS                   speed over ground and altitude (:mod:`runner.truck.gnss`)
brake, shifting        the plant's flags
=====================  ====================================================================

Per truck (kept over its trips): torque gain, tyre scale, accelerometer
mounting, steering offset.  Per trip: accelerometer biases, yaw-rate bias,
the GNSS error state.  A sensor the truck does not have
(:class:`~runner.truck.sensor_config.SensorConfig` switches) reads NaN.

``q(x, ρ) = ρ·round(x/ρ)`` (no rounding when ρ = 0).  Noise is counter-based
(:mod:`runner.truck.noise`): a truck's readings depend only on the seed, its key
and its own sample count, never on its slot or on other trucks.
"""

from __future__ import annotations

import math

import numpy as np

from estimators.frame import Frame
from estimators.vehicle_dynamics import GRAVITY, specific_force
from runner.sim.slots import only_active
from runner.truck.gnss import GnssReceiver
from runner.truck.lateral import LateralState
from runner.truck.noise import normals, sample_groups, trip_rng, truck_keys
from runner.truck.plant import PlantState
from runner.truck.sensor_config import SensorConfig
from sumo_net.trucks import TruckClass

_CHANNELS = np.arange(6, dtype=np.uint64)
_TORQUE, _ENGINE_SPEED, _WHEEL_SPEED, _ACCEL, _YAW, _STEER = range(6)
#: Noise channel of the lateral accelerometer (the GNSS model uses 7-11).
_LAT_CHANNEL = np.array([6], dtype=np.uint64)
_GNSS_SIGNALS = ("gnss_speed_mps", "gnss_altitude_m")


def _quantize(x: np.ndarray, resolution: np.ndarray | float) -> np.ndarray:
    """ρ·round(x/ρ), elementwise; x unchanged where ρ = 0."""
    resolution = np.asarray(resolution)
    if not np.any(resolution):
        return x
    safe = np.where(resolution > 0, resolution, 1.0)
    return np.where(resolution > 0, np.round(x / safe) * safe, x)


class SensorSuite:
    """Batched sensor models for ``n_slots`` trucks.

    Parameters
    ----------
    n_slots : int
        Capacity N of the fleet axis.
    config : SensorConfig
        Which sensors, and their error levels.
    seed : int
        Experiment seed; with a truck's key (and its trip's) it fixes all of that truck's errors.

    Attributes
    ----------
    key_ : ndarray of uint64 (N,)
        Noise key of the trip in each slot.
    sample_ : ndarray of uint64 (N,)
        Number of frames read for the trip in each slot.
    torque_gain_bias_, wheel_scale_error_, accel_misalignment_rad_, steering_offset_rad_ : ndarray (N,)
        Per-truck constants.
    accel_bias_mps2_, yaw_rate_bias_radps_, lat_accel_bias_mps2_ : ndarray (N,)
        Per-trip constants.
    gnss_ : GnssReceiver
        The GNSS error states.
    """

    def __init__(self, n_slots: int, config: SensorConfig, seed: int):
        self.n_slots = n_slots
        self.config = config
        self.seed = seed
        zeros = lambda: np.zeros(n_slots)  # noqa: E731
        self.key_ = np.zeros(n_slots, dtype=np.uint64)
        self.sample_ = np.zeros(n_slots, dtype=np.uint64)
        for name in ("torque_gain_bias_", "wheel_scale_error_", "accel_misalignment_rad_", "steering_offset_rad_",
                     "accel_bias_mps2_", "yaw_rate_bias_radps_", "lat_accel_bias_mps2_", "_torque_resolution",
                     "_pitch_per_accel"):
            setattr(self, name, zeros())
        self._torque_history = np.zeros((n_slots, 2))
        self.gnss_ = GnssReceiver(n_slots, config)

    def assign(self, slots: np.ndarray, truck_ids: list[str], trucks: list[TruckClass],
               trips: list[int] | None = None) -> None:
        """Draw the constants of new trips (per truck: seeded by ``(seed, truck id)``; per trip: by the trip's key).

        Parameters
        ----------
        slots : ndarray of int, shape (M,)
        truck_ids : list of str, length M
            Stable truck identifiers.
        trucks : list of TruckClass, length M
            Their classes (reference torque, chassis pitch stiffness).
        trips : list of int, length M, optional
            Trip number of each (default 0): a truck's per-truck constants are
            the same on every trip, its per-trip ones are drawn anew.
        """
        slots = np.asarray(slots, dtype=np.int64)
        trips = [0] * slots.size if trips is None else list(trips)
        if not len(truck_ids) == len(trucks) == len(trips) == slots.size:
            raise ValueError(f"SensorSuite.assign: {slots.size} slots, {len(truck_ids)} ids, {len(trucks)} trucks, "
                             f"{len(trips)} trips")
        c = self.config
        truck_key = truck_keys(self.seed, truck_ids)
        trip_key = truck_keys(self.seed, [f"{truck}#trip{trip}" for truck, trip in zip(truck_ids, trips)])
        self.key_[slots] = trip_key
        self.sample_[slots] = 0
        initial_drift = np.empty(slots.size)
        for i, (slot, truck) in enumerate(zip(slots, trucks)):
            per_truck, per_trip = trip_rng(self.seed, truck_key[i]), trip_rng(self.seed, trip_key[i])
            gain, misalignment = per_truck.standard_normal(2)
            scale, offset = per_truck.uniform(-1.0, 1.0, 2)
            accel_bias, lat_bias, initial_drift[i] = per_trip.standard_normal(3)
            self.torque_gain_bias_[slot] = np.clip(c.torque_gain_bias_std * gain, -c.torque_gain_bias_limit,
                                                   c.torque_gain_bias_limit)
            self.accel_misalignment_rad_[slot] = math.radians(c.accel_misalignment_std_deg) * misalignment
            self.wheel_scale_error_[slot] = c.wheel_scale_error_max * scale
            self.steering_offset_rad_[slot] = math.radians(c.steering_offset_max_deg) * offset
            self.accel_bias_mps2_[slot] = c.accel_bias_std_mps2 * accel_bias
            self.lat_accel_bias_mps2_[slot] = c.lat_accel_bias_std_mps2 * lat_bias
            self.yaw_rate_bias_radps_[slot] = math.radians(c.yaw_rate_bias_max_degps) * per_trip.uniform(-1.0, 1.0)
            self._torque_resolution[slot] = c.torque_resolution_rel * max(t for _, t in truck.engine_torque_curve)
            self._pitch_per_accel[slot] = truck.pitch_stiffness_rad_per_mps2 if c.chassis_pitch else 0.0
        self.gnss_.start_trip(slots, initial_drift)

    def _latency_steps(self, dt: float) -> tuple[int, float]:
        """(whole steps k, fraction f) of the torque latency τ/Δt = k + f."""
        lag = self.config.torque_latency_s / dt
        whole = math.floor(lag + 1e-9)
        return whole, max(lag - whole, 0.0)

    def _delayed_torque(self, dt: float, active: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """True torque τ = ``torque_latency_s`` ago, linearly interpolated in the step history."""
        whole, frac = self._latency_steps(dt)
        depth = whole + 2
        if self._torque_history.shape[1] < depth:
            grown = np.repeat(self._torque_history[:, -1:], depth, axis=1)
            grown[:, : self._torque_history.shape[1]] = self._torque_history
            self._torque_history = grown
        history = self._torque_history
        fresh = active & (self.sample_ == 0)
        shifted = np.where(fresh[:, None], torque[:, None], np.concatenate((torque[:, None], history[:, :-1]), axis=1))
        np.copyto(history, shifted, where=active[:, None])
        return (1.0 - frac) * history[:, whole] + frac * history[:, whole + 1]

    def read(self, t: float, dt: float, active: np.ndarray, plant: PlantState, lateral: LateralState | None,
             slope_rad: np.ndarray, altitude_m: np.ndarray | None = None) -> Frame:
        """Sensor readings of all slots at time ``t``.

        Parameters
        ----------
        t, dt : float
            Time of the readings and step length, s.
        active : ndarray of bool, shape (N,)
        plant : PlantState
            This step's plant truth.
        lateral : LateralState or None
            This step's lateral truth (None: driving straight, r_z = v_y = δ = 0).
        slope_rad : ndarray, shape (N,)
            True road slope β, rad.
        altitude_m : ndarray, shape (N,), optional
            True altitude of the truck's front, m (needed with GNSS).

        Returns
        -------
        Frame
            Readings; NaN (and False flags) in inactive slots and for sensors the truck lacks.
        """
        c = self.config
        torque_true = self._delayed_torque(dt, active, plant.engine_torque_Nm)
        signals = self._readings(slice(None), self.key_, self.sample_, torque_true, plant, lateral, slope_rad)
        signals.update(self._lateral_accel(slice(None), self.key_, self.sample_, lateral))
        gnss = {}
        if c.gnss:
            if altitude_m is None:
                raise ValueError("SensorSuite.read: a GNSS receiver needs the true altitude (altitude_m)")
            gnss = dict(zip(_GNSS_SIGNALS, self.gnss_.read(dt, active, self.key_, self.sample_, plant.speed_mps,
                                                           slope_rad, altitude_m)))
        self.sample_ += active.astype(np.uint64)
        owned = self._owned(active)
        return Frame(t_s=float(t), dt_s=float(dt), active=active.copy(), brake=plant.brake & active,
                     shifting=plant.shifting & active, **gnss,
                     **{name: only_active(owned.get(name, active), values) for name, values in signals.items()})

    def _owned(self, active: np.ndarray | bool) -> dict[str, np.ndarray | bool]:
        """Where the optional IMU channels read: ``active`` and the truck has that sensor."""
        c = self.config
        return {"accel_long_mps2": active & c.accelerometer, "yaw_rate_radps": active & c.yaw_rate_sensor,
                "steering_angle_rad": active & c.steering_sensor}

    def read_rows(self, dt: float, slot: np.ndarray, sample: np.ndarray, plant: PlantState,
                  lateral: LateralState | None, slope_rad: np.ndarray,
                  altitude_m: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The readings of whole trips at once, equal to those :meth:`read` gives step by step.

        Row i is sample ``sample[i]`` of the trip assigned to slot ``slot[i]`` (one trip per slot); the rows
        hold every sample of their trips, each trip's rows contiguous and in sample order from 0.  The
        truth (``plant``, ``lateral``, ``slope_rad``, ``altitude_m``) is per row.  The delayed torque of
        sample n with τ/Δt = k + f is (1 − f)·T[max(n − k, 0)] + f·T[max(n − k − 1, 0)], as the step history
        holds it; the GNSS error states are stepped fix by fix (:func:`runner.truck.noise.sample_groups`).

        Returns
        -------
        dict of str to ndarray (R,)
            Every signal of :data:`estimators.frame.SIGNALS` the truck has and the flags ``brake`` and
            ``shifting``; NaN for a sensor the truck lacks.
        """
        whole, frac = self._latency_steps(dt)
        n = sample.astype(np.int64)
        rows = np.arange(len(n))
        torque = plant.engine_torque_Nm
        torque_true = ((1.0 - frac) * torque[rows - np.minimum(n, whole)]
                       + frac * torque[rows - np.minimum(n, whole + 1)])
        key = self.key_[slot]
        signals = self._readings(slot, key, sample, torque_true, plant, lateral, slope_rad)
        signals.update(self._lateral_accel(slot, key, sample, lateral))
        owned = self._owned(True)
        out = {name: values if owned.get(name, True) else np.full(len(n), np.nan) for name, values in signals.items()}
        if self.config.gnss:
            if altitude_m is None:
                raise ValueError("SensorSuite.read_rows: a GNSS receiver needs the true altitude (altitude_m)")
            out.update(zip(_GNSS_SIGNALS, self._gnss_rows(dt, slot, sample, plant.speed_mps, slope_rad, altitude_m)))
        return {**out, "brake": plant.brake, "shifting": plant.shifting}

    def _gnss_rows(self, dt, slot, sample, speed_mps, slope_rad, altitude_m) -> tuple[np.ndarray, np.ndarray]:
        """GNSS speed and altitude of :meth:`read_rows`' rows: the receiver read at each fix over the slots."""
        speed, altitude = np.full(len(slot), np.nan), np.full(len(slot), np.nan)
        active = np.zeros(self.n_slots, dtype=bool)
        for n, rows in sample_groups(sample, self.gnss_.fix_every(dt)):
            at = slot[rows]
            active[:] = False
            active[at] = True
            truth = []
            for values in (speed_mps, slope_rad, altitude_m):
                full = np.full(self.n_slots, np.nan)
                full[at] = values[rows]
                truth.append(full)
            fix_speed, fix_altitude = self.gnss_.read(dt, active, self.key_, np.full(self.n_slots, n, dtype=np.uint64),
                                                      *truth)
            speed[rows], altitude[rows] = fix_speed[at], fix_altitude[at]
        return speed, altitude

    def _readings(self, at, key: np.ndarray, sample: np.ndarray, torque_true: np.ndarray, plant: PlantState,
                  lateral: LateralState | None, slope_rad: np.ndarray) -> dict[str, np.ndarray]:
        """The CAN, wheel-speed, accelerometer, yaw-rate and steering readings (module docstring), elementwise.

        ``at`` selects each element's constants (its slot; ``slice(None)``: element i is slot i), ``key`` and
        ``sample`` are each element's noise key and sample index, ``torque_true`` its delayed true torque.
        A reading of a sensor the truck lacks is computed all the same (the caller masks it).
        """
        c = self.config
        noise = normals(key, sample, _CHANNELS)
        torque = _quantize((1.0 + self.torque_gain_bias_[at]) * torque_true
                           + c.torque_noise_rel * np.abs(torque_true) * noise[:, _TORQUE], self._torque_resolution[at])
        engine_speed = _quantize(plant.engine_speed_rpm + c.engine_speed_noise_rpm * noise[:, _ENGINE_SPEED],
                                 c.engine_speed_resolution_rpm)
        gear_ratio = np.where(plant.shifting, np.nan, plant.gear_ratio)
        wheel_true = (1.0 + self.wheel_scale_error_[at]) * plant.speed_mps
        wheel = _quantize(wheel_true + c.wheel_speed_noise_mps * noise[:, _WHEEL_SPEED], c.wheel_speed_resolution_mps)
        wheel = np.where(wheel_true < c.wheel_speed_min_mps, np.nan, wheel)
        zero = np.zeros(len(sample))
        yaw_true = zero if lateral is None else lateral.yaw_rate_radps
        v_y = zero if lateral is None else lateral.lateral_velocity_mps
        steer_true = zero if lateral is None else lateral.steering_angle_rad

        tilt = self.accel_misalignment_rad_[at] + self._pitch_per_accel[at] * plant.accel_mps2
        specific = specific_force(plant.accel_mps2, v_y, yaw_true, slope_rad)
        accel_sensor = (specific * np.cos(tilt) + GRAVITY * np.cos(slope_rad) * np.sin(tilt)
                        + self.accel_bias_mps2_[at] + c.accel_noise_mps2 * noise[:, _ACCEL])
        yaw = yaw_true + self.yaw_rate_bias_radps_[at] + math.radians(c.yaw_rate_noise_degps) * noise[:, _YAW]
        steer = steer_true + self.steering_offset_rad_[at] + math.radians(c.steering_noise_deg) * noise[:, _STEER]
        return {"engine_torque_Nm": torque, "engine_speed_rpm": engine_speed, "gear_ratio": gear_ratio,
                "wheel_speed_mps": wheel, "accel_long_mps2": accel_sensor, "yaw_rate_radps": yaw,
                "steering_angle_rad": steer}

    def _lateral_accel(self, at, key: np.ndarray, sample: np.ndarray,
                       lateral: LateralState | None) -> dict[str, np.ndarray]:
        """``lat_accel_mps2`` (elementwise as :meth:`_readings`) if the truck has the lateral accelerometer."""
        c = self.config
        if not c.lateral_accelerometer:
            return {}
        noise = normals(key, sample, _LAT_CHANNEL)[:, 0]
        lat_true = np.zeros(len(sample)) if lateral is None else lateral.lateral_accel_mps2
        return {"lat_accel_mps2": lat_true + self.lat_accel_bias_mps2_[at] + c.lat_accel_noise_mps2 * noise}
