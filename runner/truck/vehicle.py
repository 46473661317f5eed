"""What an estimator is allowed to know about a truck: its nominal constants."""

from __future__ import annotations

from sumo_net.trucks import TruckClass


def nominal_vehicle(truck: TruckClass, load_kg: float) -> dict[str, float]:
    """The constants an estimator may know about a truck (its true mass only for ablation)."""
    return {
        "final_drive": truck.final_drive,
        "driveline_efficiency": truck.driveline_efficiency,
        "wheel_radius_m": truck.wheel_radius_m,
        "drag_area_m2": truck.drag_area_m2,
        "air_density_kgpm3": truck.air_density_kgpm3,
        "rolling_resistance": truck.rolling_resistance,
        "mass_true_kg": truck.mass_kg(load_kg),
        "wheelbase_m": truck.wheelbase_m,
        "cog_to_front_axle_m": 0.5 * (truck.cog_to_front_empty_m + truck.cog_to_front_full_m),
        "cornering_coefficient": truck.cornering_coefficient,
        "engine_inertia_kgm2": truck.engine_inertia_kgm2,
        "gearbox_inertia_kgm2": truck.gearbox_inertia_kgm2,
        "wheel_inertia_kgm2": truck.wheel_inertia_kgm2,
        "pitch_stiffness_rad_per_mps2": truck.pitch_stiffness_rad_per_mps2,
        "curb_mass_kg": truck.curb_mass_kg,
    }
