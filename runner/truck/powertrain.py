"""Engine, 12-speed AMT and the rotating inertia they reflect to the wheels, batched over slots.

The engine delivers at most its full-load torque, limited by the rated power
(T ≤ P_max/ω_e) and zero above the governed speed; below it drags with
``engine_drag_torque_Nm``.  Gear shifts (one gear at a time) interrupt
traction for ``shift_duration_s`` and start at least ``min_shift_interval_s``
apart:

* up when the engine speed exceeds ``shift_up_rpm`` and the next gear still
  delivers the demanded wheel force (or at least ``1 - margin/2`` of what the
  current gear can), or unconditionally at the governed speed;
* down when the engine speed falls below ``shift_down_rpm``, or (kick-down)
  when the demand exceeds the current gear's full-load force and the lower
  gear gives more than ``1/(1 - margin)`` of it.

The two full-load rules cannot undo each other at constant speed, so the AMT
does not hunt.  The equivalent mass m + m_rot(i_g) of
:func:`estimators.vehicle_dynamics.rotating_mass` includes the engine and
gearbox inertia only while the clutch is closed (not during a shift, and not
while the clutch slips below idle speed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from estimators.vehicle_dynamics import rotating_mass
from sumo_net.trucks import TruckClass

RPM_PER_RADPS = 60.0 / (2.0 * np.pi)
EPS = 1e-9


@dataclass
class GearChoice:
    """The gearbox's decision for one step, arrays (N,) (candidates: current, up, down)."""

    gear_index: np.ndarray
    up: np.ndarray
    down: np.ndarray
    shift_remaining_s: np.ndarray
    since_shift_s: np.ndarray
    ratio: np.ndarray
    gear_rpm: np.ndarray
    engine_rpm: np.ndarray
    torque_max_Nm: np.ndarray

    @property
    def shifting(self) -> np.ndarray:
        """Traction interrupted by a shift."""
        return self.shift_remaining_s > EPS


class Powertrain:
    """Per-slot engine and gearbox parameters of the assigned truck classes.

    Parameters
    ----------
    n_slots : int
        Capacity N of the fleet axis.
    max_gears : int
        Most gears any assigned truck class may have.
    kickdown_margin : float
        Relative force gain that justifies a full-load downshift (and, halved,
        the loss tolerated by a full-load upshift).
    """

    def __init__(self, n_slots: int, max_gears: int = 12, kickdown_margin: float = 0.05):
        if not 0.0 <= kickdown_margin < 1.0:
            raise ValueError(f"Powertrain: kickdown_margin must be in [0, 1), got {kickdown_margin}")
        self.n_slots = n_slots
        self.max_gears = max_gears
        self.kickdown_margin = kickdown_margin
        nan = lambda: np.full(n_slots, np.nan)  # noqa: E731
        for name in ("final_drive", "efficiency", "wheel_radius_m", "force_per_torque", "rpm_per_mps", "power_max_W",
                     "idle_rpm", "max_rpm", "drag_torque_Nm", "shift_up_rpm", "shift_down_rpm", "shift_duration_s",
                     "min_shift_interval_s", "engine_inertia_kgm2", "gearbox_inertia_kgm2", "wheel_inertia_kgm2"):
            setattr(self, name, nan())
        self.n_gears = np.ones(n_slots, dtype=np.int64)
        self.ratios = np.ones((n_slots, max_gears))
        self._ratio_row = np.arange(n_slots) * max_gears
        self._candidate_row = np.arange(n_slots) * 3
        # Full-load curves: the distinct curves of the assigned classes and which slots use each.
        self._curves: list[tuple[np.ndarray, np.ndarray]] = []
        self._curve_slots: list[np.ndarray] = []

    def assign(self, slot: int, truck: TruckClass) -> None:
        """The parameters of ``truck`` in ``slot``."""
        if len(truck.gear_ratios) > self.max_gears:
            raise ValueError(f"truck class '{truck.name}': gear_ratios has {len(truck.gear_ratios)} gears, "
                             f"more than max_gears={self.max_gears}")
        curve = np.asarray(truck.engine_torque_curve, dtype=float)
        if curve.ndim != 2 or len(curve) < 1 or np.any(np.diff(curve[:, 0]) <= 0):
            raise ValueError(f"truck class '{truck.name}': engine_torque_curve must be (rpm, N·m) points of "
                             f"rising rpm, got {truck.engine_torque_curve}")
        for name in ("engine_inertia_kgm2", "gearbox_inertia_kgm2", "wheel_inertia_kgm2"):
            if not getattr(truck, name) >= 0:
                raise ValueError(f"truck class '{truck.name}': {name} = {getattr(truck, name)!r} must be >= 0")
        values = {
            "final_drive": truck.final_drive, "efficiency": truck.driveline_efficiency,
            "wheel_radius_m": truck.wheel_radius_m,
            "force_per_torque": truck.final_drive * truck.driveline_efficiency / truck.wheel_radius_m,
            "rpm_per_mps": truck.final_drive / truck.wheel_radius_m * RPM_PER_RADPS,
            "power_max_W": truck.engine_max_power_W, "idle_rpm": truck.engine_idle_rpm,
            "max_rpm": truck.engine_max_rpm, "drag_torque_Nm": truck.engine_drag_torque_Nm,
            "shift_up_rpm": truck.shift_up_rpm, "shift_down_rpm": truck.shift_down_rpm,
            "shift_duration_s": truck.shift_duration_s, "min_shift_interval_s": truck.min_shift_interval_s,
            "engine_inertia_kgm2": truck.engine_inertia_kgm2, "gearbox_inertia_kgm2": truck.gearbox_inertia_kgm2,
            "wheel_inertia_kgm2": truck.wheel_inertia_kgm2,
        }
        for name, value in values.items():
            getattr(self, name)[slot] = value
        n = len(truck.gear_ratios)
        self.n_gears[slot] = n
        self.ratios[slot] = truck.gear_ratios[-1]
        self.ratios[slot, :n] = truck.gear_ratios
        self._assign_curve(slot, curve)

    def _assign_curve(self, slot: int, curve: np.ndarray) -> None:
        for uses in self._curve_slots:
            uses[slot] = False
        for (rpm, torque), uses in zip(self._curves, self._curve_slots):
            if np.array_equal(rpm, curve[:, 0]) and np.array_equal(torque, curve[:, 1]):
                uses[slot] = True
                return
        self._curves.append((curve[:, 0].copy(), curve[:, 1].copy()))
        self._curve_slots.append(np.zeros(self.n_slots, dtype=bool))
        self._curve_slots[-1][slot] = True

    def ratio_of(self, gear_index: np.ndarray) -> np.ndarray:
        """i_g of each slot's gear index (0 = first)."""
        return self.ratios.ravel().take(self._ratio_row + gear_index)

    def cruise_gear(self, slots: np.ndarray, speed_mps: np.ndarray) -> np.ndarray:
        """Gear index with the highest engine speed not above ``shift_up_rpm`` (top gear if none)."""
        rpm = speed_mps[:, None] * self.rpm_per_mps[slots, None] * self.ratios[slots]
        gears = np.arange(self.max_gears)[None, :]
        fits = (rpm <= self.shift_up_rpm[slots, None]) & (gears < self.n_gears[slots, None])
        return np.where(fits.any(axis=1), fits.argmax(axis=1), self.n_gears[slots] - 1)

    def full_load_torque(self, rpm: np.ndarray) -> np.ndarray:
        """Full-load torque at engine speeds ``rpm`` (N, G): min(curve, P_max/ω), 0 above the governed speed.

        The curve is interpolated linearly between its points and held flat
        beyond its ends; one ``np.interp`` per distinct curve in the fleet.
        """
        torque = np.zeros_like(rpm)
        for (curve_rpm, curve_torque), uses in zip(self._curves, self._curve_slots):
            torque = np.where(uses[:, None], np.interp(rpm, curve_rpm, curve_torque), torque)
        torque = np.minimum(torque, self.power_max_W[:, None] / (np.maximum(rpm, 1.0) / RPM_PER_RADPS))
        return np.where(rpm > self.max_rpm[:, None] + EPS, 0.0, torque)

    def full_load_force(self, gear_index: np.ndarray, speed_mps: np.ndarray) -> np.ndarray:
        """Full-load wheel force in ``gear_index`` at ``speed_mps``, N."""
        ratio = self.ratio_of(gear_index)
        engine_rpm = np.maximum(speed_mps * self.rpm_per_mps * ratio, self.idle_rpm)
        return self.full_load_torque(engine_rpm[:, None])[:, 0] * ratio * self.force_per_torque

    def inertial_mass(self, mass_kg: np.ndarray, gear_ratio: np.ndarray, engine_coupled: np.ndarray) -> np.ndarray:
        """m + m_rot(i_g), kg (:func:`estimators.vehicle_dynamics.rotating_mass`)."""
        return mass_kg + rotating_mass(gear_ratio, self.final_drive, self.efficiency, self.wheel_radius_m,
                                       self.engine_inertia_kgm2, self.gearbox_inertia_kgm2, self.wheel_inertia_kgm2,
                                       engine_coupled)

    def choose_gear(self, dt: float, active: np.ndarray, gear_index: np.ndarray, speed_mps: np.ndarray,
                    demand_N: np.ndarray, shift_remaining_s: np.ndarray, since_shift_s: np.ndarray) -> GearChoice:
        """Finish running shifts, decide new ones (module docstring), and the engaged gear's engine state."""
        remaining = np.maximum(shift_remaining_s - dt, 0.0)
        since = since_shift_s + dt
        candidates = np.stack((gear_index, np.minimum(gear_index + 1, self.n_gears - 1),
                               np.maximum(gear_index - 1, 0)), axis=1)
        ratios = self.ratios.ravel().take(self._ratio_row[:, None] + candidates)
        rpm_gears = (speed_mps * self.rpm_per_mps)[:, None] * ratios
        engine_rpms = np.maximum(rpm_gears, self.idle_rpm[:, None])
        torque_full = self.full_load_torque(engine_rpms)
        force_cur, force_up, force_down = (torque_full * ratios * self.force_per_torque[:, None]).T
        rpm = rpm_gears[:, 0]
        margin = self.kickdown_margin
        free = (remaining <= EPS) & (since >= self.min_shift_interval_s - EPS)
        up = free & (gear_index < self.n_gears - 1) & (
            ((rpm > self.shift_up_rpm) & (force_up >= np.minimum(demand_N, force_cur * (1.0 - 0.5 * margin))))
            | (rpm >= self.max_rpm))
        down = free & ~up & (gear_index > 0) & (
            (rpm < self.shift_down_rpm) | ((demand_N > force_cur) & (force_down * (1.0 - margin) > force_cur)))
        up &= active
        down &= active
        start = up | down
        pick = self._candidate_row + up + 2 * down
        ratio, gear_rpm, engine_rpm, torque_max = (
            x.ravel().take(pick) for x in (ratios, rpm_gears, engine_rpms, torque_full))
        return GearChoice(gear_index=gear_index + up - down, up=up, down=down,
                          shift_remaining_s=np.where(start, self.shift_duration_s, remaining),
                          since_shift_s=np.where(start, 0.0, since), ratio=ratio, gear_rpm=gear_rpm,
                          engine_rpm=engine_rpm, torque_max_Nm=torque_max)
