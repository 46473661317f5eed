"""The columns of a run's step record and their values at one step.

Names through :mod:`analysis.rundir` (``true.*``, ``sensor.*``, ``fault.*``,
``<variant>.<output>``); the README's "Step columns" table says what each
holds.
"""

from __future__ import annotations

import numpy as np

from analysis.rundir import (
    POSITION_COLUMNS, TRIP_COLUMN, estimate_column, fault_column, sensor_column, true_column,
)
from estimators.bank import EstimatorBank
from estimators.base import FLAG_OUTPUTS
from estimators.frame import FLAGS, SIGNALS, Frame
from runner.sim.sumo_io import FleetReading
from runner.truck.lateral import LateralState, heading_from_sumo_angle
from runner.truck.plant import PlantState

#: Plant truth recorded as ``true.<name>``.
PLANT_TRUTH = (
    "speed_mps", "accel_mps2", "engine_torque_Nm", "engine_speed_rpm", "gear_ratio", "traction_force_N",
    "brake_force_N", "rolling_resistance_N", "grade_resistance_N", "aero_drag_N", "cornering_drag_N",
    "yaw_coupling_N", "inertial_mass_kg", "wheel_power_W", "mass_kg",
)
#: Lateral truth recorded as ``true.<name>``.
LATERAL_TRUTH = (
    "yaw_rate_radps", "steering_angle_rad", "lateral_velocity_mps", "lateral_accel_mps2", "front_lateral_force_N",
    "rear_lateral_force_N",
)



def recorded_columns(bank: EstimatorBank, fault_labels: list[str], sumo_energy: bool = False) -> dict[str, np.dtype]:
    """Every column of a step record and its dtype (besides t_s, truck_id, slot, edge)."""
    f8, b1 = np.dtype(np.float64), np.dtype(bool)
    cols: dict[str, np.dtype] = {TRIP_COLUMN: np.dtype(np.int16)}
    cols.update({name: f8 for name in POSITION_COLUMNS})
    if sumo_energy:
        cols[true_column("sumo_wheel_power_W")] = f8
    cols.update({true_column(name): f8 for name in ("slope_rad", "heading_rad", "sumo_accel_mps2")})
    cols[true_column("gear")] = np.dtype(np.int8)
    cols.update({true_column(name): f8 for name in PLANT_TRUTH + LATERAL_TRUTH})
    cols.update({true_column("shifting"): b1, true_column("brake"): b1})
    cols.update({sensor_column(name): f8 for name in SIGNALS})
    cols.update({sensor_column(name): b1 for name in FLAGS})
    cols.update({fault_column(label): b1 for label in fault_labels})
    for variant, est in bank.estimators_.items():
        for output in est.outputs:
            cols[estimate_column(variant, output)] = b1 if output in FLAG_OUTPUTS else f8
    return cols


def record_values(
    reading: FleetReading, trips: np.ndarray, plant: PlantState, lateral: LateralState, frame: Frame, faults: dict,
    estimates: dict, sumo_energy: bool,
) -> dict[str, np.ndarray]:
    """One step's arrays of every :func:`recorded_columns` column (``reading``: the :class:`FleetReading`;
    ``trips``: each slot's trip number)."""
    x_m, y_m, z_m = reading.position_m.T
    values = {TRIP_COLUMN: trips, "x_m": x_m, "y_m": y_m, "z_m": z_m, "lane_pos_m": reading.lane_pos_m}
    truth = {
        "slope_rad": reading.slope_rad,
        "heading_rad": heading_from_sumo_angle(reading.angle_deg),
        "sumo_accel_mps2": reading.accel_mps2,
        "gear": plant.gear,
        "shifting": plant.shifting,
        "brake": plant.brake,
        **{name: getattr(plant, name) for name in PLANT_TRUTH},
        **{name: getattr(lateral, name) for name in LATERAL_TRUTH},
    }
    if sumo_energy:
        truth["sumo_wheel_power_W"] = reading.sumo_wheel_power_W
    values.update({true_column(name): array for name, array in truth.items()})
    values.update({sensor_column(name): getattr(frame, name) for name in SIGNALS + FLAGS})
    values.update({fault_column(label): on for label, on in faults.items()})
    for variant, outputs in estimates.items():
        values.update({estimate_column(variant, key): array for key, array in outputs.items()})
    return values
