"""One truck of a recorded run as a real vehicle's log and vehicle file (the input of ``massgrade estimate``).

The worked example of the log format, and the check that ``massgrade
estimate`` runs the estimators exactly as a SUMO run does: the sensor frame
the estimators saw becomes the log's columns, the truck's constants the
vehicle file, and the truth the references::

    time_s           <- t_s                      engine_torque_nm <- sensor.engine_torque_Nm
    speed_mps        <- sensor.wheel_speed_mps   gear_ratio       <- sensor.gear_ratio
    accel_mps2       <- sensor.accel_long_mps2   yaw_rate_radps   <- sensor.yaw_rate_radps
    steer_angle_rad  <- sensor.steering_angle_rad brake, shifting <- sensor.brake, sensor.shifting
    mass_ref_kg      <- true.mass_kg             slope_ref_deg    <- true.slope_rad in degrees
    altitude_m       <- z_m (the truck's front)
    lat_accel_mps2, gnss_speed_mps, gnss_altitude_m <- the sensor columns of the same name, when the truck had them

A truck that drove several trips is exported one trip at a time, named by the
trip's id (``<truck_id>.trip<k>`` after its first).

Vehicle file: the truck's ``vehicle.*`` constants from ``trucks.parquet``
and its class's engine-brake torque; ``initial_mass_kg`` is left out, so the
estimators start from their own guesses, as in the run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.rundir import read_steps, read_trucks, sensor_column, step_columns, true_column, vehicle_column
from sumo_net.files import write_text_atomic
from runner.logs.frames import LogError
from runner.logs.vehicle_file import VEHICLE_KEYS
from runner.logs.vehicle_log import SIGNAL_COLUMNS
from sumo_net.files import write_csv_atomic
from sumo_net.trucks import TRUCK_CLASSES

#: Log column <- recorded step column.
LOG_FROM_STEPS = {
    "time_s": "t_s",
    "speed_mps": sensor_column("wheel_speed_mps"),
    "accel_mps2": sensor_column("accel_long_mps2"),
    "engine_torque_nm": sensor_column("engine_torque_Nm"),
    "gear_ratio": sensor_column("gear_ratio"),
    "yaw_rate_radps": sensor_column("yaw_rate_radps"),
    "steer_angle_rad": sensor_column("steering_angle_rad"),
    "brake": sensor_column("brake"),
    "shifting": sensor_column("shifting"),
    "mass_ref_kg": true_column("mass_kg"),
    "slope_ref_deg": true_column("slope_rad"),
    "altitude_m": "z_m",
}


def truck_log(run_dir: str | Path, truck_id: str) -> pd.DataFrame:
    """The truck's (or trip's) recorded steps in the log format (module docstring), one row per step.

    Raises
    ------
    LogError
        The run has no such truck or trip (the message lists those it has).
    """
    trucks = read_trucks(run_dir).set_index("vehicle_id")
    if truck_id not in trucks.index:
        raise LogError(f"{run_dir}: no truck {truck_id!r} (the run has: {', '.join(trucks.index.astype(str))})")
    recorded = set(step_columns(run_dir))
    optional = {name: sensor_column(name) for name in SIGNAL_COLUMNS if sensor_column(name) in recorded}
    steps = read_steps(run_dir, ["truck_id", *LOG_FROM_STEPS.values(), *optional.values()],
                       trucks=[str(trucks.loc[truck_id, "truck_id"])])
    steps = steps[steps["truck_id"].astype(str) == truck_id]
    columns = {**LOG_FROM_STEPS, **{name: column for name, column in optional.items() if steps[column].notna().any()}}
    log = pd.DataFrame({column: steps[recorded].to_numpy() for column, recorded in columns.items()})
    log["slope_ref_deg"] = np.degrees(log["slope_ref_deg"])
    log[["brake", "shifting"]] = log[["brake", "shifting"]].astype(int)
    return log


def truck_vehicle_toml(run_dir: str | Path, truck_id: str) -> str:
    """The truck's vehicle file (module docstring) as TOML text."""
    row = read_trucks(run_dir).set_index("vehicle_id").loc[truck_id]
    values = {key: float(row[vehicle_column(key)]) for key in VEHICLE_KEYS if vehicle_column(key) in row.index}
    values["engine_brake_torque_nm"] = TRUCK_CLASSES[row["truck_class"]].engine_drag_torque_Nm
    lines = [f"# {truck_id} of {run_dir} ({row['truck_class']}, true mass {row['mass_true_kg']:g} kg)"]
    return "\n".join(lines + [f"{key} = {value!r}" for key, value in values.items()]) + "\n"


def export_truck(run_dir: str | Path, truck_id: str, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``out_dir/<truck_id>.csv`` (the log) and ``out_dir/<truck_id>.toml`` (the vehicle file), atomically."""
    out_dir = Path(out_dir)
    log_path, vehicle_path = out_dir / f"{truck_id}.csv", out_dir / f"{truck_id}.toml"
    write_csv_atomic(truck_log(run_dir, truck_id), log_path, float_format="%.17g")
    write_text_atomic(vehicle_path, truck_vehicle_toml(run_dir, truck_id))
    return log_path, vehicle_path
