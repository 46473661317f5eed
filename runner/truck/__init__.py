"""The truck between SUMO and the estimators: plant, lateral model, sensors, faults, noise, energy.

:mod:`~runner.truck.driver`: the driver's wandering desired speed
:mod:`~runner.truck.energy`: SUMO's energy model as an independent truth of the wheel power
:mod:`~runner.truck.faults`: fault injection on sensor frames
:mod:`~runner.truck.gnss`: GNSS speed over ground and altitude
:mod:`~runner.truck.lateral`: lateral truth from SUMO's heading, a single-track model
:mod:`~runner.truck.noise`: counter-based random numbers, seeded per truck
:mod:`~runner.truck.plant`: the longitudinal plant: what the truck can do of what SUMO asks
:mod:`~runner.truck.powertrain`: engine, 12-speed AMT and their rotating inertia
:mod:`~runner.truck.sensor_config`: sensor error levels (``[sensors]``) and the named sensor sets
:mod:`~runner.truck.sensors`: the truth as the truck's own sensors report it
:mod:`~runner.truck.vehicle`: what an estimator may know of a truck: its nominal constants
"""

from runner.truck.driver import DriverExcitation, DriverModel
from runner.truck.energy import ENERGY_EMISSION_CLASS, traction_force_from_sumo_N, wheel_power_from_sumo_W
from runner.truck.faults import KINDS, FaultInjector, FaultSpec, paper_faults
from runner.truck.lateral import LateralModel, LateralState, heading_from_sumo_angle
from runner.truck.plant import PlantState, TruckPlant
from runner.truck.sensor_config import (
    CHANNEL_SWITCHES, ERROR_GROUPS, GROUP_CHANNEL, NOT_ERRORS, POSITIVE_FIELDS, PRESETS, SensorConfig,
    error_source_fields, with_errors,
)
from runner.truck.sensors import SensorSuite
from runner.truck.vehicle import nominal_vehicle

__all__ = [
    "CHANNEL_SWITCHES", "ENERGY_EMISSION_CLASS", "ERROR_GROUPS", "GROUP_CHANNEL", "KINDS", "NOT_ERRORS",
    "POSITIVE_FIELDS", "PRESETS", "DriverExcitation", "DriverModel", "FaultInjector", "FaultSpec", "LateralModel",
    "LateralState",
    "PlantState", "SensorConfig", "SensorSuite", "TruckPlant", "error_source_fields", "heading_from_sumo_angle",
    "nominal_vehicle", "paper_faults", "traction_force_from_sumo_N", "wheel_power_from_sumo_W", "with_errors",
]
