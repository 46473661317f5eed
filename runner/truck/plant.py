"""Longitudinal truck plant: what the truck can do of what SUMO asks for.

Each step the driver (SUMO's car-following model) wants a speed v* at the
end of the step.  The plant finds the engine torque, gear and brake force
that produce it and integrates the body-frame balance of
:mod:`estimators.vehicle_dynamics`,

.. math::

    (m + m_{rot}(i_g))\\,\\frac{v_k - v_{k-1}}{\\Delta t} - m\\,v_y r_z
        = F_t - F_b - F_c - \\tfrac12 C_d A \\rho\\, v_k|v_k| - m g (f \\cos\\beta + \\sin\\beta),

backward Euler: every speed-dependent term (air drag, the single-track
lateral terms v_y, F_c of :class:`runner.truck.lateral.LateralModel`) is
evaluated at the end-of-step speed v_k, with the step's yaw rate and the slope
SUMO reports after its move, so the balance holds exactly between the
quantities a frame reports at t_k.  Where the plant follows v* (the common
case: SUMO chooses v* under :meth:`TruckPlant.speed_bound`) the terms are
evaluated at v_k = v* directly; where torque or brake saturate, v_k solves
the balance by fixed-point iteration, v ← v_{k−1} + Δt (F − R(v)) / m_eq,
whose contraction Δt·R'(v)/m_eq is about 1e-3, so :data:`SOLVER_ITERATIONS`
leave a residual below 1e-9 of the force.  The load transfer of the lateral
model uses the previous step's acceleration.

The engine torque T is limited by the full-load curve, the rated power, zero
above the governed speed and during a shift, and −T_drag (engine brake)
below; the same F_t = T i_g i_0 η / r_e holds for motoring torque, so the
estimators' force model is exact whenever the clutch is closed.  Below idle
speed the clutch slips: the engine runs at idle and passes its torque through
(no engine brake, no engine inertia).  A truck asked to stand still
(v = v* = 0) is held by the brakes.  The speed never goes negative.

Everything is batched over a fleet axis of ``n_slots``; trucks of different
classes mix (class parameters are expanded into per-slot arrays by
:meth:`TruckPlant.assign`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators.vehicle_dynamics import (aero_drag, grade_resistance, longitudinal_acceleration, rolling_resistance,
                                         yaw_coupling)
from runner.sim.slots import only_active
from runner.truck.lateral import LateralModel, LateralState
from runner.truck.powertrain import EPS, Powertrain
from sumo_net.trucks import TruckClass

#: Fixed-point iterations of the backward-Euler speed where the plant cannot follow the wish.
SOLVER_ITERATIONS = 3


@dataclass
class PlantState:
    """Truth of the longitudinal plant after one step, all arrays of shape (N,).

    Inactive slots hold NaN (floats), 0 (gear) or False (flags).  The forces
    are the terms of the balance (module docstring) as the step used them.

    Attributes
    ----------
    speed_mps : achieved speed v_x at the end of the step (send to SUMO).
    accel_mps2 : achieved acceleration v̇_x over the step.
    engine_torque_Nm : engine output torque T (negative: engine brake; 0 while shifting).
    engine_speed_rpm : engine speed (idle while the clutch slips).
    gear : engaged (during a shift: target) gear, 1 = first; 0 in an empty slot.
    gear_ratio : i_g of ``gear``.
    shifting : traction interrupted by a gear shift.
    brake : service brake applied (or truck held at standstill).
    traction_force_N : F_t = T·i_g·i_0·η / r_e at the wheels.
    brake_force_N : service-brake force F_b, positive against forward motion
        (at standstill the holding force, negative when holding against rolling back).
    rolling_resistance_N : m·g·f·cos β (0 while held at standstill).
    grade_resistance_N : m·g·sin β.
    aero_drag_N : ½·C_d·A·ρ·v_k|v_k|.
    cornering_drag_N : F_yf·sin δ.
    yaw_coupling_N : m·v_y·r_z.
    inertial_mass_kg : m + m_rot(i_g), the equivalent mass of the step.
    wheel_power_W : (F_t − F_b)·(v_start + v_end)/2, the mean net wheel power.
    mass_kg : true mass m.
    """

    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    engine_torque_Nm: np.ndarray
    engine_speed_rpm: np.ndarray
    gear: np.ndarray
    gear_ratio: np.ndarray
    shifting: np.ndarray
    brake: np.ndarray
    traction_force_N: np.ndarray
    brake_force_N: np.ndarray
    rolling_resistance_N: np.ndarray
    grade_resistance_N: np.ndarray
    aero_drag_N: np.ndarray
    cornering_drag_N: np.ndarray
    yaw_coupling_N: np.ndarray
    inertial_mass_kg: np.ndarray
    wheel_power_W: np.ndarray
    mass_kg: np.ndarray


class TruckPlant:
    """Batched longitudinal plant for a fleet of ``n_slots`` trucks.

    Parameters
    ----------
    n_slots : int
        Capacity N of the fleet axis.
    max_gears : int
        Most gears any assigned truck class may have.
    kickdown_margin : float
        See :class:`runner.truck.powertrain.Powertrain`.
    sync_tolerance_mps : float
        Speed difference above which :meth:`sync_speed` adopts SUMO's speed.
    lateral : LateralModel, optional
        The single-track model whose cornering drag and v_y·r_z enter the
        balance; None: straight-line driving (no lateral terms).

    Attributes
    ----------
    speed_mps_ : ndarray (N,)
        Current speed of each slot.
    accel_mps2_ : ndarray (N,)
        Acceleration of the last step (the lateral model's load transfer).
    gear_index_ : ndarray of int (N,)
        Engaged gear, 0 = first.
    shift_remaining_s_ : ndarray (N,)
        Time left in the current traction interruption.
    since_shift_s_ : ndarray (N,)
        Time since the start of the last shift.
    mass_kg_ : ndarray (N,)
        True mass of each slot.
    """

    def __init__(self, n_slots: int, max_gears: int = 12, kickdown_margin: float = 0.05,
                 sync_tolerance_mps: float = 1e-3, lateral: LateralModel | None = None):
        if n_slots < 1:
            raise ValueError(f"TruckPlant: n_slots must be >= 1, got {n_slots}")
        self.n_slots = n_slots
        self.sync_tolerance_mps = sync_tolerance_mps
        self.powertrain = Powertrain(n_slots, max_gears, kickdown_margin)
        self.lateral = lateral
        self.speed_mps_ = np.zeros(n_slots)
        self.accel_mps2_ = np.zeros(n_slots)
        self.gear_index_ = np.zeros(n_slots, dtype=np.int64)
        self.shift_remaining_s_ = np.zeros(n_slots)
        self.since_shift_s_ = np.full(n_slots, np.inf)
        self.mass_kg_ = np.full(n_slots, np.nan)
        self._rolling = np.full(n_slots, np.nan)
        self._aero = np.full(n_slots, np.nan)  # ½·C_d·A·ρ
        self._brake_force_max = np.full(n_slots, np.nan)

    def assign(self, slots: np.ndarray, trucks: list[TruckClass], load_kg: np.ndarray,
               speed_mps: np.ndarray) -> None:
        """Put new trucks into ``slots`` with fresh state.

        Parameters
        ----------
        slots : ndarray of int, shape (M,)
        trucks : list of TruckClass, length M
        load_kg : ndarray, shape (M,)
            Payload of each new truck, kg.
        speed_mps : ndarray, shape (M,)
            Speed at insertion; the gear is chosen for it (the highest engine
            speed not above ``shift_up_rpm``).
        """
        slots = np.asarray(slots, dtype=np.int64)
        load_kg = np.broadcast_to(np.asarray(load_kg, dtype=float), slots.shape)
        speed_mps = np.broadcast_to(np.asarray(speed_mps, dtype=float), slots.shape)
        if len(trucks) != slots.size:
            raise ValueError(f"TruckPlant.assign: {len(trucks)} trucks for {slots.size} slots")
        for slot, truck, load in zip(slots, trucks, load_kg):
            if load < 0 or not np.isfinite(load):
                raise ValueError(f"truck class '{truck.name}': load_kg must be >= 0, got {load}")
            self.powertrain.assign(int(slot), truck)
            mass = truck.mass_kg(float(load))
            self.mass_kg_[slot] = mass
            self._rolling[slot] = truck.rolling_resistance
            self._aero[slot] = 0.5 * truck.drag_area_m2 * truck.air_density_kgpm3
            self._brake_force_max[slot] = truck.max_brake_decel_mps2 * mass
        self.speed_mps_[slots] = np.maximum(speed_mps, 0.0)
        self.accel_mps2_[slots] = 0.0
        self.shift_remaining_s_[slots] = 0.0
        self.since_shift_s_[slots] = np.inf
        self.gear_index_[slots] = self.powertrain.cruise_gear(slots, self.speed_mps_[slots])

    def _speed_terms(self, active: np.ndarray, speed: np.ndarray, yaw_rate: np.ndarray):
        """The speed-dependent terms at ``speed``: (air drag, cornering drag, m·v_y·r_z, lateral state), N."""
        aero = aero_drag(self._aero, speed)
        if self.lateral is None:
            zero = np.zeros(self.n_slots)
            return aero, zero, zero, None
        lateral = self.lateral.state(active, speed, yaw_rate, self.accel_mps2_)
        coupling = yaw_coupling(self.mass_kg_, lateral.lateral_velocity_mps, yaw_rate)
        return aero, np.nan_to_num(lateral.cornering_drag_N), np.nan_to_num(coupling), lateral

    def _resistance(self, active, speed, yaw_rate) -> np.ndarray:
        """R(v) = ½ρC_dA v|v| + F_c(v) − m v_y(v) r_z, the speed-dependent part of the balance, N."""
        aero, drag_c, coupling, _ = self._speed_terms(active, speed, yaw_rate)
        return aero + drag_c - coupling

    def _solve_speed(self, dt, active, v0, m_eq, traction, brake, rolling, grade, yaw_rate, start):
        """v ≥ 0 solving the balance with every speed-dependent term at v (module docstring), from ``start``."""
        v = start
        for _ in range(SOLVER_ITERATIONS):
            aero, drag_c, coupling, _ = self._speed_terms(active, v, yaw_rate)
            accel = longitudinal_acceleration(traction, brake, drag_c, aero, rolling, grade, coupling, m_eq)
            v = np.maximum(v0 + dt * accel, 0.0)
        return v

    def speed_bound(self, dt: float, slope_rad: np.ndarray, yaw_rate_radps: np.ndarray | None = None) -> np.ndarray:
        """Highest speed each truck can reach by the end of the next step, m/s.

        Full load in the engaged gear (no traction while a shift runs), with
        this step's slope and yaw rate: v_max solves the balance with
        F_t = F_t,max and F_b = 0.  The runner gives this to SUMO as the
        vehicle's maximum speed, so that SUMO's car-following (leaders,
        junctions, curve speed limits ahead) chooses the speed and never asks
        for more than the truck can do.
        """
        active = np.isfinite(self.mass_kg_)
        yaw = np.zeros(self.n_slots) if yaw_rate_radps is None else np.nan_to_num(yaw_rate_radps)
        v = self.speed_mps_
        pt = self.powertrain
        ratio = pt.ratio_of(self.gear_index_)
        coupled = (self.shift_remaining_s_ <= dt + EPS) & (v * pt.rpm_per_mps * ratio >= pt.idle_rpm)
        traction = np.where(self.shift_remaining_s_ > dt + EPS, 0.0, pt.full_load_force(self.gear_index_, v))
        m_eq = pt.inertial_mass(self.mass_kg_, ratio, coupled)
        rolling = rolling_resistance(self.mass_kg_, self._rolling, slope_rad)
        grade = grade_resistance(self.mass_kg_, slope_rad)
        return self._solve_speed(dt, active, v, m_eq, traction, 0.0, rolling, grade, yaw, v)

    def step(self, dt: float, active: np.ndarray, speed_wish_mps: np.ndarray, slope_rad: np.ndarray,
             yaw_rate_radps: np.ndarray | None = None) -> tuple[PlantState, LateralState | None]:
        """Advance every active slot by ``dt``.

        Parameters
        ----------
        dt : float
            Step length, s.
        active : ndarray of bool, shape (N,)
            Slots holding a truck; the others are left untouched.
        speed_wish_mps : ndarray, shape (N,)
            Speed the driver asks for at the end of the step (in the runner:
            SUMO's choice under :meth:`speed_bound`).
        slope_rad : ndarray, shape (N,)
            Road slope β, rad (``radians(vehicle.getSlope)``), uphill positive.
        yaw_rate_radps : ndarray, shape (N,), optional
            r_z over the step (:meth:`runner.truck.lateral.LateralModel.yaw_rate`); 0 if omitted.

        Returns
        -------
        PlantState
        LateralState or None
            The lateral model's state at the achieved speed (None without a lateral model).
        """
        pt, m, v0 = self.powertrain, self.mass_kg_, self.speed_mps_
        yaw = np.zeros(self.n_slots) if yaw_rate_radps is None else np.nan_to_num(yaw_rate_radps)
        hold = (speed_wish_mps <= EPS) & (v0 <= EPS)
        f_roll = np.where(hold, 0.0, rolling_resistance(m, self._rolling, slope_rad))
        f_grade = grade_resistance(m, slope_rad)
        resist_wish = self._resistance(active, speed_wish_mps, yaw)
        ratio_now = pt.ratio_of(self.gear_index_)
        m_eq_now = pt.inertial_mass(m, ratio_now, self.shift_remaining_s_ <= dt + EPS)
        demand_now = np.where(hold, 0.0, m_eq_now * (speed_wish_mps - v0) / dt + f_roll + f_grade + resist_wish)

        gear = pt.choose_gear(dt, active, self.gear_index_, v0, demand_now, self.shift_remaining_s_,
                              self.since_shift_s_)
        shifting = gear.shifting
        clutch_closed = gear.gear_rpm >= pt.idle_rpm
        m_eq = pt.inertial_mass(m, gear.ratio, clutch_closed & ~shifting)
        demand = np.where(hold, 0.0, m_eq * (speed_wish_mps - v0) / dt + f_roll + f_grade + resist_wish)
        force_per_torque = gear.ratio * pt.force_per_torque
        torque_min = np.where(clutch_closed, -pt.drag_torque_Nm, 0.0)
        torque = np.where(shifting | hold, 0.0, np.clip(demand / force_per_torque, torque_min, gear.torque_max_Nm))
        f_traction = torque * force_per_torque
        f_brake = np.clip(f_traction - demand, 0.0, self._brake_force_max)
        follows = np.abs(f_traction - f_brake - demand) <= 1e-9 * np.maximum(np.abs(demand), 1.0)
        solved = self._solve_speed(dt, active, v0, m_eq, f_traction, f_brake, f_roll, f_grade, yaw, speed_wish_mps)
        v_new = np.where(hold, 0.0, np.where(follows, np.maximum(speed_wish_mps, 0.0), solved))
        aero, drag_c, coupling, lateral = self._speed_terms(active, v_new, yaw)
        accel = (v_new - v0) / dt
        # where the speed is held at zero, the brake closes the balance exactly
        clamped = hold | (v_new <= 0.0)
        f_brake = np.where(clamped, f_traction - f_roll - f_grade - aero - drag_c + coupling - m_eq * accel, f_brake)
        self._commit(active, v_new, accel, gear)
        forces = {"traction_force_N": f_traction, "brake_force_N": f_brake, "rolling_resistance_N": f_roll,
                  "grade_resistance_N": f_grade, "aero_drag_N": aero, "cornering_drag_N": drag_c,
                  "yaw_coupling_N": coupling, "inertial_mass_kg": m_eq}
        return self._plant_state(active, v0, v_new, accel, torque, gear, hold, forces), lateral

    def _commit(self, active, v_new, accel, gear) -> None:
        for state, value in ((self.speed_mps_, v_new), (self.accel_mps2_, accel), (self.gear_index_, gear.gear_index),
                             (self.shift_remaining_s_, gear.shift_remaining_s), (self.since_shift_s_, gear.since_shift_s)):
            np.copyto(state, value, where=active)

    def _plant_state(self, active, v0, v_new, accel, torque, gear, hold, forces) -> PlantState:
        return PlantState(
            speed_mps=only_active(active, v_new),
            accel_mps2=only_active(active, accel),
            engine_torque_Nm=only_active(active, torque),
            engine_speed_rpm=only_active(active, gear.engine_rpm),
            gear=np.where(active, gear.gear_index + 1, 0),
            gear_ratio=only_active(active, gear.ratio),
            shifting=gear.shifting & active,
            brake=(hold | (forces["brake_force_N"] > EPS)) & active,
            wheel_power_W=only_active(active, (forces["traction_force_N"] - forces["brake_force_N"]) * 0.5 * (v0 + v_new)),
            mass_kg=only_active(active, self.mass_kg_),
            **{name: only_active(active, value) for name, value in forces.items()},
        )

    def sync_speed(self, active: np.ndarray, speed_sumo_mps: np.ndarray) -> int:
        """Adopt SUMO's speed where SUMO could not follow the plant.

        Where an active slot's SUMO speed differs from the plant's by more
        than ``sync_tolerance_mps`` (safety braking, teleport, insertion
        constraints) the plant takes SUMO's speed and re-selects the gear
        for it as at :meth:`assign`.

        Returns
        -------
        int
            Number of slots corrected.
        """
        corrected = active & (np.abs(speed_sumo_mps - self.speed_mps_) > self.sync_tolerance_mps)
        slots = np.flatnonzero(corrected)
        if slots.size:
            self.speed_mps_[slots] = np.maximum(speed_sumo_mps[slots], 0.0)
            self.gear_index_[slots] = self.powertrain.cruise_gear(slots, self.speed_mps_[slots])
        return int(slots.size)
