"""Truck classes: the physical parameters of each kind of truck in a fleet.

A :class:`TruckClass` is the one source of truth for a truck's parameters.
:func:`vtype_params` turns one into the ``<param>`` entries of a SUMO vType
(so that the route file carries the truth and SUMO and the runner agree), and
:func:`truck_class_from_params` reads them back, so a user's own route file
can define its own trucks with the same keys.

References
----------
* VECTO generic 40 t tractor (EU CO2 certification tool): curb 8229 kg,
  r_e ≈ 0.49 m, f ≈ 0.006, C_d·A ≈ 5.3 m², i_0 = 2.64, 12-speed AMT
  14.93 … 1.00, 1.0 s traction interruption, ≥ 2 s between shifts.
* Liu 2025 (WEVJ 16(3):172), Table 1: 6000 kg truck, r_e = 0.6 m,
  η = 0.92, ρ = 1.206 kg/m³, A ≈ 7 m², C_d ≈ 0.8 (the table's two values are
  swapped in the published extraction); payloads 0 / 3000 / 5000 kg.
* Rotating inertias: VECTO takes the engine's "inertia including flywheel"
  and a per-wheel inertia by tyre dimension as component inputs (VECTO user
  manual, engine and vehicle editors); heavy-duty diesels of 11-13 l with
  flywheel and clutch have J_e ≈ 2.5-4 kg·m², truck wheels with tyres 10-20
  kg·m² each.  The values below are typical of each class within those
  ranges, not one truck's measured data: the 12.8 l tractor J_e = 3.0,
  gearbox input side J_g = 0.2, 12 wheels of ≈ 14 kg·m² (J_w = 170); the
  rigid truck's 6-7 l engine J_e = 1.5, J_g = 0.1, 6 wheels (J_w = 72).
  Reflected through (i_g·i_0)², the tractor's equivalent mass in first gear
  (i_g·i_0 = 39.4) is 19.8 t above its mass, 0.8 t in top gear.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

#: Prefix of every massgrade parameter in a vType's ``<param key=...>``.
PARAM_PREFIX = "massgrade."


@dataclass(frozen=True)
class TruckClass:
    """Physical parameters of one class of truck.

    Attributes
    ----------
    name : str
        Class name used in route files and summaries (e.g. ``"rigid_6t"``).
    curb_mass_kg : float
        Mass of the empty truck (tractor plus empty trailer), kg.
    max_payload_kg : float
        Largest load, kg; loads are drawn from [0, max_payload_kg].
    length_m : float
        Overall length, m (SUMO vType ``length``).
    wheel_radius_m : float
        Dynamic rolling radius r_e, m.
    rolling_resistance : float
        Rolling-resistance coefficient f.
    drag_area_m2 : float
        Drag area C_d·A, m².
    air_density_kgpm3 : float
        Air density ρ, kg/m³.
    final_drive : float
        Axle ratio i_0.
    gear_ratios : tuple of float
        Transmission ratios i_g, first gear first.
    driveline_efficiency : float
        η from engine flywheel to wheels.
    engine_max_power_W : float
        Rated engine power P_max, W.
    engine_torque_curve : tuple of (float, float)
        Full-load curve as (engine speed rpm, torque N·m) points, rising rpm.
    engine_idle_rpm, engine_max_rpm : float
        Idle and governed speeds, rev/min.
    engine_drag_torque_Nm : float
        Motoring (engine-brake) torque at the flywheel, N·m (positive number).
    shift_up_rpm, shift_down_rpm : float
        AMT shift schedule: shift up above, down below these engine speeds.
    shift_duration_s : float
        Traction interruption per shift, s.
    min_shift_interval_s : float
        Least time between two shifts, s.
    engine_inertia_kgm2 : float
        J_e, engine with flywheel and clutch, kg·m².
    gearbox_inertia_kgm2 : float
        J_g, gearbox input side (turns with the engine), kg·m².
    wheel_inertia_kgm2 : float
        J_w, every wheel with its tyre, brake and axle shaft, summed, kg·m²
        (see :func:`estimators.vehicle_dynamics.rotating_mass`).
    max_brake_decel_mps2 : float
        Service-brake capability, m/s².
    wheelbase_m : float
        Distance front axle to (effective) rear axle, m.
    cog_to_front_empty_m, cog_to_front_full_m : float
        Distance centre of mass to front axle, empty and fully loaded, m;
        interpolated linearly in the load.
    cornering_coefficient : float
        Axle cornering stiffness per unit axle load, C_α / F_z, 1/rad.
    cog_height_m : float
        Height of the centre of mass, m (chassis pitch under acceleration).
    pitch_stiffness_rad_per_mps2 : float
        Chassis pitch per unit longitudinal acceleration, rad/(m/s²).
    """

    name: str
    curb_mass_kg: float
    max_payload_kg: float
    length_m: float
    wheel_radius_m: float
    rolling_resistance: float
    drag_area_m2: float
    air_density_kgpm3: float
    final_drive: float
    gear_ratios: tuple[float, ...]
    driveline_efficiency: float
    engine_max_power_W: float
    engine_torque_curve: tuple[tuple[float, float], ...]
    engine_idle_rpm: float
    engine_max_rpm: float
    engine_drag_torque_Nm: float
    shift_up_rpm: float
    shift_down_rpm: float
    shift_duration_s: float
    min_shift_interval_s: float
    engine_inertia_kgm2: float
    gearbox_inertia_kgm2: float
    wheel_inertia_kgm2: float
    max_brake_decel_mps2: float
    wheelbase_m: float
    cog_to_front_empty_m: float
    cog_to_front_full_m: float
    cornering_coefficient: float
    cog_height_m: float
    pitch_stiffness_rad_per_mps2: float

    def mass_kg(self, load_kg: float) -> float:
        """Total mass with ``load_kg`` of payload, kg."""
        return self.curb_mass_kg + load_kg


#: Twelve-speed AMT ratios of the VECTO generic tractor.
VECTO_12_SPEED = (14.93, 11.64, 9.02, 7.04, 5.64, 4.40, 3.39, 2.65, 2.05, 1.60, 1.28, 1.00)

RIGID_6T = TruckClass(
    name="rigid_6t",
    curb_mass_kg=6000.0,
    max_payload_kg=5000.0,
    length_m=8.5,
    wheel_radius_m=0.6,
    rolling_resistance=0.0065,
    drag_area_m2=0.8 * 7.0,
    air_density_kgpm3=1.206,
    final_drive=4.11,
    gear_ratios=VECTO_12_SPEED,
    driveline_efficiency=0.92,
    engine_max_power_W=160e3,
    engine_torque_curve=((600.0, 500.0), (1000.0, 850.0), (1200.0, 900.0), (1600.0, 900.0), (2000.0, 760.0), (2300.0, 640.0)),
    engine_idle_rpm=600.0,
    engine_max_rpm=2300.0,
    engine_drag_torque_Nm=90.0,
    shift_up_rpm=1900.0,
    shift_down_rpm=1000.0,
    shift_duration_s=1.0,
    min_shift_interval_s=2.0,
    engine_inertia_kgm2=1.5,
    gearbox_inertia_kgm2=0.1,
    wheel_inertia_kgm2=72.0,
    max_brake_decel_mps2=5.0,
    wheelbase_m=4.2,
    cog_to_front_empty_m=1.8,
    cog_to_front_full_m=2.5,
    cornering_coefficient=6.0,
    cog_height_m=1.2,
    pitch_stiffness_rad_per_mps2=0.004,
)

TRACTOR_40T = TruckClass(
    name="tractor_40t",
    curb_mass_kg=8229.0 + 7500.0,
    max_payload_kg=24000.0,
    length_m=16.5,
    wheel_radius_m=0.492,
    rolling_resistance=0.006,
    drag_area_m2=5.3,
    air_density_kgpm3=1.188,
    final_drive=2.64,
    gear_ratios=VECTO_12_SPEED,
    driveline_efficiency=0.93,
    engine_max_power_W=325e3,
    engine_torque_curve=((560.0, 1100.0), (800.0, 1900.0), (1000.0, 2300.0), (1300.0, 2300.0), (1600.0, 2000.0), (1900.0, 1630.0), (2100.0, 1400.0)),
    engine_idle_rpm=560.0,
    engine_max_rpm=2100.0,
    engine_drag_torque_Nm=200.0,
    shift_up_rpm=1600.0,
    shift_down_rpm=900.0,
    shift_duration_s=1.0,
    min_shift_interval_s=2.0,
    engine_inertia_kgm2=3.0,
    gearbox_inertia_kgm2=0.2,
    wheel_inertia_kgm2=170.0,
    max_brake_decel_mps2=4.5,
    wheelbase_m=7.5,
    cog_to_front_empty_m=3.0,
    cog_to_front_full_m=4.6,
    cornering_coefficient=5.5,
    cog_height_m=1.5,
    pitch_stiffness_rad_per_mps2=0.003,
)

#: Built-in truck classes by name.
TRUCK_CLASSES: dict[str, TruckClass] = {c.name: c for c in (RIGID_6T, TRACTOR_40T)}


def _encode(value: object) -> str:
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):
        return " ".join(f"{a:g}:{b:g}" for a, b in value)
    if isinstance(value, tuple):
        return " ".join(f"{v:g}" for v in value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def vtype_params(truck: TruckClass, load_kg: float) -> dict[str, str]:
    """The vType ``<param>`` entries that describe a truck of this class.

    Keys are ``massgrade.<field>`` for every :class:`TruckClass` field plus
    ``massgrade.load_kg``; values are strings as SUMO stores them.  The vType's
    own ``mass`` attribute must be ``truck.mass_kg(load_kg)``.
    """
    params = {PARAM_PREFIX + k: _encode(v) for k, v in asdict(truck).items()}
    params[PARAM_PREFIX + "load_kg"] = repr(float(load_kg))
    return params


def truck_class_from_params(params: dict[str, str], source: str = "<vType>") -> tuple[TruckClass, float]:
    """Read a truck class and its load back from vType params.

    Parameters
    ----------
    params : dict
        ``key -> value`` of the vType's ``<param>`` children.
    source : str
        Where they came from, for error messages (file and vType id).

    Returns
    -------
    truck : TruckClass
    load_kg : float

    Raises
    ------
    ValueError
        A parameter is missing or cannot be parsed; the message names it.
    """
    values: dict[str, object] = {}
    for f in fields(TruckClass):
        key = PARAM_PREFIX + f.name
        if key not in params:
            raise ValueError(f"{source}: missing vType param '{key}'")
        text = params[key]
        try:
            if f.name == "name":
                values[f.name] = text
            elif f.name == "engine_torque_curve":
                values[f.name] = tuple(tuple(float(x) for x in pair.split(":")) for pair in text.split())
            elif f.name == "gear_ratios":
                values[f.name] = tuple(float(x) for x in text.split())
            else:
                values[f.name] = float(text)
        except ValueError as err:
            raise ValueError(f"{source}: vType param '{key}' = {text!r} is not valid ({err})") from None
    try:
        load_kg = float(params[PARAM_PREFIX + "load_kg"])
    except KeyError:
        raise ValueError(f"{source}: missing vType param '{PARAM_PREFIX}load_kg'") from None
    return TruckClass(**values), load_kg
