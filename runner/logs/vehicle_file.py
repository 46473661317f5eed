"""The vehicle file of ``massgrade estimate``: one real vehicle's constants (TOML, SI units).

Every key is optional; a missing key takes the default below, the built-in
6 t rigid truck's constant (:data:`sumo_net.trucks.RIGID_6T`, the paper's
test truck)::

    final_drive = 4.11             # axle ratio i_0
    driveline_efficiency = 0.92    # η, engine to wheels
    wheel_radius_m = 0.6           # dynamic rolling radius r_e
    drag_area_m2 = 5.6             # C_d·A
    air_density_kgpm3 = 1.206      # ρ
    rolling_resistance = 0.0065    # f
    wheelbase_m = 4.2              # front axle to (effective) rear axle L
    cog_to_front_axle_m = 2.15     # centre of mass to front axle l_f (mean of empty and full)
    cornering_coefficient = 6.0    # axle cornering stiffness per unit axle load C_α/F_z, 1/rad
    engine_brake_torque_nm = 90.0  # engine-brake (motoring) torque, N·m: bounds negative engine_torque_nm
    # initial_mass_kg = 12000.0    # the mass estimators' starting guess; default: each estimator's own
    #                              # (20000 kg; rls_mf 15000 kg), as in a SUMO run

An unknown key, a value that is not a number, or a value out of its range
raises :class:`runner.logs.frames.LogError` naming the file, the key and the value.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from runner.logs.frames import LogError
from runner.truck.vehicle import nominal_vehicle
from sumo_net.files import read_toml
from sumo_net.trucks import RIGID_6T

_RIGID = nominal_vehicle(RIGID_6T, 0.0)

#: key -> (default, lowest, highest, meaning); None default: not set.  Bounds are exclusive
#: for the keys that must be positive, inclusive otherwise (see :func:`_check`).
VEHICLE_KEYS: dict[str, tuple[float | None, float, float, str]] = {
    "final_drive": (_RIGID["final_drive"], 0.0, 50.0, "axle ratio i_0"),
    "driveline_efficiency": (_RIGID["driveline_efficiency"], 0.0, 1.0, "driveline efficiency η"),
    "wheel_radius_m": (_RIGID["wheel_radius_m"], 0.1, 3.0, "dynamic rolling radius r_e, m"),
    "drag_area_m2": (_RIGID["drag_area_m2"], 0.0, 30.0, "drag area C_d·A, m²"),
    "air_density_kgpm3": (_RIGID["air_density_kgpm3"], 0.5, 2.0, "air density ρ, kg/m³"),
    "rolling_resistance": (_RIGID["rolling_resistance"], 0.0, 0.05, "rolling-resistance coefficient f"),
    "wheelbase_m": (_RIGID["wheelbase_m"], 1.0, 20.0, "wheelbase L, m"),
    "cog_to_front_axle_m": (_RIGID["cog_to_front_axle_m"], 0.0, 20.0, "centre of mass to front axle l_f, m"),
    "cornering_coefficient": (_RIGID["cornering_coefficient"], 0.0, 50.0, "cornering stiffness per axle load, 1/rad"),
    "engine_brake_torque_nm": (RIGID_6T.engine_drag_torque_Nm, 0.0, 10_000.0, "engine-brake torque, N·m"),
    "initial_mass_kg": (None, 500.0, 200_000.0, "starting guess of the mass estimators, kg"),
    "engine_inertia_kgm2": (None, 0.0, 100.0, "engine with flywheel and clutch J_e, kg·m² (unknown if absent)"),
    "gearbox_inertia_kgm2": (None, 0.0, 100.0, "gearbox input side J_g, kg·m² (unknown if absent)"),
    "wheel_inertia_kgm2": (None, 0.0, 5000.0, "all wheels with tyres J_w, kg·m² (unknown if absent)"),
    "pitch_stiffness_rad_per_mps2": (None, 0.0, 0.1, "chassis pitch per unit acceleration k_p, rad per m/s² "
                                     "(unknown if absent)"),
    "curb_mass_kg": (None, 500.0, 200_000.0, "mass of the empty truck, kg (unknown if absent)"),
}
#: Keys that may be zero (the others must be strictly inside their range's lower bound).
_MAY_BE_ZERO = ("rolling_resistance", "engine_brake_torque_nm", "engine_inertia_kgm2", "gearbox_inertia_kgm2",
                "wheel_inertia_kgm2", "pitch_stiffness_rad_per_mps2")
#: Vehicle constants an estimator may do without: NaN when the file does not give them.
_OPTIONAL = ("engine_inertia_kgm2", "gearbox_inertia_kgm2", "wheel_inertia_kgm2", "pitch_stiffness_rad_per_mps2",
             "curb_mass_kg")


@dataclass(frozen=True)
class VehicleFile:
    """A validated vehicle file.

    Attributes
    ----------
    source : str
        The file, for messages.
    values : dict of str to float or None
        Every key of :data:`VEHICLE_KEYS`, given or default.
    """

    source: str
    values: dict[str, float | None]

    @property
    def initial_mass_kg(self) -> float | None:
        """The mass estimators' starting guess, or None for their own."""
        return self.values["initial_mass_kg"]

    @property
    def engine_brake_torque_nm(self) -> float:
        """Largest engine-brake torque, N·m (positive)."""
        return self.values["engine_brake_torque_nm"]

    def vehicle_params(self, mass_true_kg: float) -> dict[str, float]:
        """The :data:`estimators.frame.VEHICLE_FIELDS` values for one slot."""
        fields = ("final_drive", "driveline_efficiency", "wheel_radius_m", "drag_area_m2", "air_density_kgpm3",
                  "rolling_resistance", "wheelbase_m", "cog_to_front_axle_m", "cornering_coefficient")
        optional = {k: float("nan") if self.values[k] is None else self.values[k] for k in _OPTIONAL}
        return {**{k: self.values[k] for k in fields}, **optional, "mass_true_kg": mass_true_kg}


def _check(source: str, key: str, value: object) -> float:
    _default, low, high, meaning = VEHICLE_KEYS[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise LogError(f"{source}: {key} = {value!r} must be a number ({meaning})")
    above = value >= low if key in _MAY_BE_ZERO else value > low
    if not (above and value <= high):
        bracket = "[" if key in _MAY_BE_ZERO else "("
        raise LogError(f"{source}: {key} = {value!r} is out of range {bracket}{low:g}, {high:g}] ({meaning})")
    return float(value)


def read_vehicle_file(path: str | Path) -> VehicleFile:
    """Read and validate a vehicle file (module docstring).

    Raises
    ------
    FileNotFoundError
        No such file.
    LogError
        Not valid TOML, an unknown key, a wrong type or an out-of-range value.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"vehicle file not found: {path}")
    source = str(path)
    try:
        document = read_toml(path)
    except ValueError as err:
        raise LogError(str(err)) from None
    unknown = sorted(set(document) - set(VEHICLE_KEYS))
    if unknown:
        raise LogError(f"{source}: unknown key {unknown[0]!r} (= {document[unknown[0]]!r}; "
                       f"allowed: {', '.join(VEHICLE_KEYS)})")
    values = {key: default for key, (default, *_rest) in VEHICLE_KEYS.items()}
    values.update({key: _check(source, key, value) for key, value in document.items()})
    if values["cog_to_front_axle_m"] >= values["wheelbase_m"]:
        raise LogError(f"{source}: cog_to_front_axle_m = {values['cog_to_front_axle_m']!r} must be less than "
                       f"wheelbase_m = {values['wheelbase_m']!r}")
    return VehicleFile(source, values)
