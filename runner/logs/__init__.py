"""Real vehicles' logs: read and check them, run the estimators on them, export bench trucks as logs.

:mod:`~runner.logs.export`: one truck of a recorded run as a vehicle log and vehicle file
:mod:`~runner.logs.frames`: an estimator bank stepped over logged sensor frames, without SUMO
:mod:`~runner.logs.log_file`: a log file (CSV or parquet) as a table
:mod:`~runner.logs.user_log`: ``massgrade estimate``: one vehicle's log through the estimators, scored
:mod:`~runner.logs.vehicle_file`: the vehicle file: one real vehicle's constants
:mod:`~runner.logs.vehicle_log`: a vehicle's log read, checked and turned into frame signals
"""

from runner.logs.export import export_truck, truck_log
from runner.logs.frames import FrameStepper, LogError
from runner.logs.log_file import read_table
from runner.logs.user_log import estimate_vehicle_log
from runner.logs.vehicle_file import VEHICLE_KEYS, read_vehicle_file
from runner.logs.vehicle_log import read_vehicle_log, slope_from_altitude

__all__ = [
    "VEHICLE_KEYS", "FrameStepper", "LogError", "estimate_vehicle_log", "export_truck", "read_table",
    "read_vehicle_file", "read_vehicle_log", "slope_from_altitude", "truck_log",
]
