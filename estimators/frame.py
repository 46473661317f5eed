"""The one contract between whatever produces sensor readings and the estimators.

A :class:`Frame` is one time step of sensor readings for every slot of a fleet
axis of length N.  The runner builds one per simulation step from its sensor
models; ``massgrade estimate`` builds them from a user's log.  A
:class:`VehicleParams` holds the per-slot constants an estimator is allowed to
know (nominal driveline and resistance parameters, never the true mass except
for ablation studies).

Conventions
-----------
* Every per-slot field is a float64 (or bool) array of shape ``(N,)``.
* A missing reading (sensor dropout, CAN frame lost) is ``NaN``.  An estimator
  that needs a missing reading does not update that slot at that step.
* SI units throughout: N·m, rad, rad/s, m/s, m/s², kg.  Angles in radians.
* ``active[i]`` is False for an empty slot; nothing about that slot may change.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from estimators.vehicle_dynamics import aero_drag, tractive_force

#: Names of the per-slot float signals of a frame, in recording order.
SIGNALS: tuple[str, ...] = (
    "engine_torque_Nm",
    "engine_speed_rpm",
    "gear_ratio",
    "wheel_speed_mps",
    "accel_long_mps2",
    "yaw_rate_radps",
    "steering_angle_rad",
    "lat_accel_mps2",
    "gnss_speed_mps",
    "gnss_altitude_m",
)
#: Signals a sensor set may lack entirely; they may be omitted when constructing a :class:`Frame` (then NaN).
OPTIONAL_SIGNALS: tuple[str, ...] = ("lat_accel_mps2", "gnss_speed_mps", "gnss_altitude_m")
#: Names of the per-slot boolean flags of a frame.
FLAGS: tuple[str, ...] = ("brake", "shifting")

#: Names of the per-slot vehicle constants, in recording order.
VEHICLE_FIELDS: tuple[str, ...] = (
    "final_drive",
    "driveline_efficiency",
    "wheel_radius_m",
    "drag_area_m2",
    "air_density_kgpm3",
    "rolling_resistance",
    "mass_true_kg",
    "wheelbase_m",
    "cog_to_front_axle_m",
    "cornering_coefficient",
    "engine_inertia_kgm2",
    "gearbox_inertia_kgm2",
    "wheel_inertia_kgm2",
)
#: Vehicle constants an estimator may do without (the turning model's lateral constants, the
#: rotating inertias); they may be omitted when constructing :class:`VehicleParams` and are then NaN.
OPTIONAL_FIELDS: tuple[str, ...] = ("wheelbase_m", "cog_to_front_axle_m", "cornering_coefficient",
                                    "engine_inertia_kgm2", "gearbox_inertia_kgm2", "wheel_inertia_kgm2")


@dataclass
class Frame:
    """Sensor readings of all N slots at one time step.

    Attributes
    ----------
    t_s : float
        Time of the readings, s.
    dt_s : float
        Time since the previous frame, s (the estimators' sampling time).
    active : ndarray of bool, shape (N,)
        Slot holds a truck this step.
    engine_torque_Nm : ndarray, shape (N,)
        Engine output torque T as reported on CAN, N·m.
    engine_speed_rpm : ndarray, shape (N,)
        Engine speed, rev/min.
    gear_ratio : ndarray, shape (N,)
        Transmission ratio i_g of the engaged gear, NaN in neutral.
    wheel_speed_mps : ndarray, shape (N,)
        Vehicle speed from the wheel-speed sensors, v_x, m/s (NaN below the
        sensor's reliable speed).
    accel_long_mps2 : ndarray, shape (N,)
        Longitudinal accelerometer a_sen = v̇_x − v_y·r_z + g·sin β (+ errors), m/s².
    yaw_rate_radps : ndarray, shape (N,)
        Yaw rate r_z, rad/s, positive counter-clockwise seen from above.
    steering_angle_rad : ndarray, shape (N,)
        Front road-wheel angle δ, rad, positive to the left.
    lat_accel_mps2 : ndarray, shape (N,), optional
        Lateral accelerometer (body y, positive left), a_y ≈ v_x·r_z in a
        steady turn, m/s²; NaN without one.
    gnss_speed_mps : ndarray, shape (N,), optional
        GNSS speed over ground (horizontal), m/s; NaN between fixes or without GNSS.
    gnss_altitude_m : ndarray, shape (N,), optional
        GNSS altitude, m; NaN between fixes or without GNSS.
    brake : ndarray of bool, shape (N,)
        Brake switch (service brake applied).
    shifting : ndarray of bool, shape (N,)
        Gear shift in progress (traction interrupted).
    """

    t_s: float
    dt_s: float
    active: np.ndarray
    engine_torque_Nm: np.ndarray
    engine_speed_rpm: np.ndarray
    gear_ratio: np.ndarray
    wheel_speed_mps: np.ndarray
    accel_long_mps2: np.ndarray
    yaw_rate_radps: np.ndarray
    steering_angle_rad: np.ndarray
    brake: np.ndarray
    shifting: np.ndarray
    lat_accel_mps2: np.ndarray | None = None
    gnss_speed_mps: np.ndarray | None = None
    gnss_altitude_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in OPTIONAL_SIGNALS:
            if getattr(self, name) is None:
                setattr(self, name, np.full(self.active.shape, np.nan))

    @property
    def n_slots(self) -> int:
        """Length N of the fleet axis."""
        return self.active.shape[0]

    @classmethod
    def empty(cls, n_slots: int, dt_s: float) -> Frame:
        """A frame of N inactive slots with every reading missing."""
        nan = lambda: np.full(n_slots, np.nan)  # noqa: E731
        return cls(
            t_s=0.0,
            dt_s=dt_s,
            active=np.zeros(n_slots, dtype=bool),
            **{name: nan() for name in SIGNALS},
            **{name: np.zeros(n_slots, dtype=bool) for name in FLAGS},
        )

    def take(self, index: np.ndarray) -> Frame:
        """The sub-frame of the slots in ``index`` (copies)."""
        values = {
            f.name: (getattr(self, f.name)[index] if f.name not in ("t_s", "dt_s") else getattr(self, f.name))
            for f in fields(self)
        }
        return Frame(**values)


@dataclass
class VehicleParams:
    """Per-slot vehicle constants known to the estimators.

    Attributes
    ----------
    final_drive : ndarray, shape (N,)
        Axle ratio i_0.
    driveline_efficiency : ndarray, shape (N,)
        η from engine to wheels.
    wheel_radius_m : ndarray, shape (N,)
        Dynamic rolling radius r_e, m.
    drag_area_m2 : ndarray, shape (N,)
        Drag area C_d·A, m².
    air_density_kgpm3 : ndarray, shape (N,)
        ρ, kg/m³.
    rolling_resistance : ndarray, shape (N,)
        Rolling-resistance coefficient f.
    mass_true_kg : ndarray, shape (N,)
        True mass, for ablation only (slope filters told to use the true mass);
        NaN where unknown, as in a user's log.
    wheelbase_m : ndarray, shape (N,), optional
        Front axle to (effective) rear axle L, m.
    cog_to_front_axle_m : ndarray, shape (N,), optional
        Nominal distance l_f from the centre of mass to the front axle, m.
    cornering_coefficient : ndarray, shape (N,), optional
        Axle cornering stiffness per unit axle load C_α / F_z, 1/rad.
        The three lateral fields feed the steady-state single-track model of
        the dynamic slope model (lateral speed v_y and cornering drag); a
        slot where they are NaN gets no dynamic-model update.
    engine_inertia_kgm2, gearbox_inertia_kgm2, wheel_inertia_kgm2 : ndarray, shape (N,), optional
        Rotating inertias J_e, J_g, J_w, kg·m², for the gear-dependent
        equivalent mass of :func:`estimators.vehicle_dynamics.rotating_mass`.
    """

    final_drive: np.ndarray
    driveline_efficiency: np.ndarray
    wheel_radius_m: np.ndarray
    drag_area_m2: np.ndarray
    air_density_kgpm3: np.ndarray
    rolling_resistance: np.ndarray
    mass_true_kg: np.ndarray
    wheelbase_m: np.ndarray | None = None
    cog_to_front_axle_m: np.ndarray | None = None
    cornering_coefficient: np.ndarray | None = None
    engine_inertia_kgm2: np.ndarray | None = None
    gearbox_inertia_kgm2: np.ndarray | None = None
    wheel_inertia_kgm2: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in OPTIONAL_FIELDS:
            if getattr(self, name) is None:
                setattr(self, name, np.full(self.final_drive.shape, np.nan))

    @property
    def n_slots(self) -> int:
        """Length N of the fleet axis."""
        return self.final_drive.shape[0]

    @classmethod
    def empty(cls, n_slots: int) -> VehicleParams:
        """Parameters for N slots, all NaN until a truck is assigned."""
        return cls(**{name: np.full(n_slots, np.nan) for name in VEHICLE_FIELDS})

    def assign(self, slots: np.ndarray, **values: np.ndarray | float) -> None:
        """Set the constants of ``slots`` in place (one keyword per field)."""
        unknown = set(values) - set(VEHICLE_FIELDS)
        if unknown:
            raise KeyError(f"unknown vehicle parameter(s): {sorted(unknown)}")
        for name, value in values.items():
            getattr(self, name)[slots] = value

    def tractive_force(self, engine_torque_Nm: np.ndarray, gear_ratio: np.ndarray) -> np.ndarray:
        """Wheel tractive force from engine torque, F = T·i_g·i_0·η / r_e, N (:func:`vehicle_dynamics.tractive_force`)."""
        return tractive_force(engine_torque_Nm, gear_ratio, self.final_drive, self.driveline_efficiency,
                              self.wheel_radius_m)

    @property
    def aero_coefficient(self) -> np.ndarray:
        """½·C_d·A·ρ, the aerodynamic drag per squared speed, N·s²/m²."""
        return 0.5 * self.drag_area_m2 * self.air_density_kgpm3

    def drag_force(self, speed_mps: np.ndarray) -> np.ndarray:
        """Aerodynamic drag, ½·C_d·A·ρ·v|v|, N (:func:`vehicle_dynamics.aero_drag`)."""
        return aero_drag(self.aero_coefficient, speed_mps)
