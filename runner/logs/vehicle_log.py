"""One real vehicle's recorded log: read the file, check every column, turn it into frame signals.

The log (CSV or parquet) has one row per sample and these columns, SI units,
fixed names (other columns are ignored):

=====================  ===========  ==========================================================
``time_s``             required     s; strictly increasing, may be irregular and have gaps
``speed_mps``          required     vehicle speed (wheel speed), m/s
``accel_mps2``         optional     longitudinal accelerometer (specific force v̇ + g·sin β), m/s²
``engine_torque_nm``   } one of     engine torque, N·m (negative = engine brake) …
``gear_ratio``         } the two    … with the gearbox ratio i_g (empty while shifting)
``traction_force_n``   }            or the traction force at the wheels, N
``yaw_rate_radps``     optional     yaw rate, rad/s, positive counter-clockwise
``steer_angle_rad``    optional     front road-wheel angle, rad, positive left
``lat_accel_mps2``     optional     lateral accelerometer, m/s², positive left
``gnss_speed_mps``     optional     GNSS speed over ground, m/s (empty between fixes)
``gnss_altitude_m``    optional     GNSS altitude, m (empty between fixes): a sensor the estimators may use
``brake``              optional     service brake applied, 0/1 (empty = 0)
``shifting``           optional     gear shift in progress, 0/1 (empty = 0)
``mass_ref_kg``        optional     reference mass for scoring, kg
``slope_ref_deg``      optional     reference road slope for scoring, degrees, positive uphill
``altitude_m``         optional     altitude, m: slope reference when there is no slope_ref_deg
                                    (a scoring reference only, never an estimator input)
=====================  ===========  ==========================================================

An empty cell is a missing sample of that signal: the estimators that need
it hold their state at that sample.

Reading and checking (:func:`read_vehicle_log`):

* **The file** (:func:`runner.logs.log_file.read_table`).  A log without
  rows, a column of the wrong type (a date, a duration, true/false where a
  number belongs), text that is not a number or an infinite value is
  refused with one line naming the file, the column, the row and the value.
* **Time.** Each row is one frame with its own sampling time
  Δt_k = t_k − t_{k−1}, rounded to the microsecond (log time stamps carry no
  more); the estimators take Δt per frame (the slope filters' prediction and
  Q = q·Δt, the differentiated wheel speed (v_k − v_{k−1})/Δt_k), so an
  irregular log is filtered at its own instants and the estimates are written
  at the log's own ``time_s``.  A **gap** — Δt_k > ``max_gap_s`` (default five
  times the median interval) — is one missing sample for the estimators: one
  empty frame is stepped just before row k, every estimator holds its state
  there, and row k starts a new wheel-speed difference instead of
  differentiating across the gap.
* **Acceleration.** Without ``accel_mps2`` the accelerometer signal is NaN.
  Nothing is derived in its place: the speed's derivative is v̇ only,
  without the accelerometer's g·sin β, so slope filters fed it would report
  a flat road and the mass regressions would have no grade term.  The
  estimators that need an accelerometer (their ``requires``) then report NaN
  (:func:`runner.logs.user_log.run_estimators`); ``rls_mf`` and the joint
  EKF estimate from the torque balance and the wheel speed.
* **Slope reference from altitude.** With s = ∫v dt (trapezoidal) the
  distance along the road, dh/ds = sin β, so β_ref = asin(Δh / Δs) over a
  window of ``altitude_window_m`` (default 50 m) centred on each sample:
  Δh = h(s + W/2) − h(s − W/2), h interpolated in s, the window clipped at
  the ends of the log; NaN where less than W/2 of road is inside it.
* **Unit checks.** On the 1st and 99th percentiles (isolated spikes and
  injected faults pass): speed above 40 m/s (144 km/h, faster than any truck
  drives) looks like km/h (a km/h log that stays below 40 km/h passes),
  |acceleration| above 15 m/s², |yaw rate| above 2 rad/s looks like deg/s,
  |steer angle| above 1 rad looks like degrees or a steering-wheel angle,
  engine torque below twice the vehicle's ``engine_brake_torque_nm`` looks
  like a flipped sign, a mass reference below 500 kg looks like tonnes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from runner.logs.frames import LogError
from runner.logs.log_file import read_table
from runner.logs.vehicle_file import VehicleFile

#: Required columns of a log.
REQUIRED_COLUMNS = ("time_s", "speed_mps")
#: Every column a log may have, numeric ones first, then the 0/1 flags.
NUMERIC_COLUMNS = ("time_s", "speed_mps", "accel_mps2", "engine_torque_nm", "gear_ratio", "traction_force_n",
                   "yaw_rate_radps", "steer_angle_rad", "lat_accel_mps2", "gnss_speed_mps", "gnss_altitude_m",
                   "mass_ref_kg", "slope_ref_deg", "altitude_m")
#: Log columns that are frame signals of the same name (the optional channels of a better-equipped truck).
SIGNAL_COLUMNS = ("lat_accel_mps2", "gnss_speed_mps", "gnss_altitude_m")
FLAG_COLUMNS = ("brake", "shifting")
#: Unit checks: column -> (lowest 1st percentile, highest 99th percentile, what is wrong); torque is separate.
RANGE_CHECKS = {
    "speed_mps": (-1.0, 40.0, "speeds above 40 m/s (144 km/h, faster than any truck drives) look like km/h; "
                              "give m/s"),
    "accel_mps2": (-15.0, 15.0, "|acceleration| above 15 m/s² is not a vehicle's; give m/s²"),
    "lat_accel_mps2": (-15.0, 15.0, "|lateral acceleration| above 15 m/s² is not a vehicle's; give m/s²"),
    "gnss_speed_mps": (-1.0, 40.0, "GNSS speeds above 40 m/s look like km/h; give m/s"),
    "yaw_rate_radps": (-2.0, 2.0, "|yaw rate| above 2 rad/s looks like deg/s; give rad/s"),
    "steer_angle_rad": (-1.0, 1.0, "|angle| above 1 rad looks like degrees or a steering-wheel angle; "
                                   "give the front road-wheel angle in rad"),
    "gear_ratio": (0.0, 50.0, "a gearbox ratio is positive (empty while shifting)"),
    "mass_ref_kg": (500.0, 200_000.0, "a mass reference below 500 kg looks like tonnes; give kg"),
    "slope_ref_deg": (-45.0, 45.0, "road slopes steeper than 45° are not roads; give degrees"),
}
#: Default gap threshold in median sample intervals.
GAP_FACTOR = 5.0
#: Resolution of log time stamps the sampling times are rounded to, in decimal digits of seconds.
TIME_DIGITS = 6


@dataclass(frozen=True)
class VehicleLog:
    """A checked log, as frame signals.

    Attributes
    ----------
    source : str
    time_s : ndarray (R,)
    signals : dict of str to ndarray (R,)
        Every :data:`~estimators.frame.SIGNALS` and :data:`~estimators.frame.FLAGS` entry.
    traction_given : bool
        The log gave ``traction_force_n`` (mapped as in the module docstring).
    accel_given : bool
        The log gave ``accel_mps2``; without it the accelerometer signal is NaN (nothing is derived
        in its place: the speed's derivative lacks the accelerometer's g·sin β).
    segment_start : ndarray of bool (R,)
        Rows that start a gap-free segment (the first row and every row after a gap).
    mass_ref_kg, slope_ref_deg : ndarray (R,) or None
        References for scoring.
    slope_reference : str or None
        ``"slope_ref_deg"``, ``"altitude_m"`` or None.
    """

    source: str
    time_s: np.ndarray
    signals: dict[str, np.ndarray]
    traction_given: bool
    accel_given: bool
    segment_start: np.ndarray
    mass_ref_kg: np.ndarray | None
    slope_ref_deg: np.ndarray | None
    slope_reference: str | None

    @property
    def sample_intervals_s(self) -> np.ndarray:
        """Δt_k = t_k − t_{k−1} rounded to the microsecond (R − 1,)."""
        return np.round(np.diff(self.time_s), TIME_DIGITS)


def _numeric(table: pd.DataFrame, column: str, source: str) -> np.ndarray:
    """The column as float (NaN = empty cell); refuses dates, durations, true/false and text that is not a number."""
    dtype = table[column].dtype
    if not (pd.api.types.is_numeric_dtype(dtype) or pd.api.types.is_object_dtype(dtype)
            or pd.api.types.is_string_dtype(dtype)) or pd.api.types.is_bool_dtype(dtype):
        raise LogError(f"{source}: column {column!r} holds {dtype} values: give numbers (SI units)")
    values = pd.to_numeric(table[column], errors="coerce")
    bad = values.isna() & table[column].notna()
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise LogError(f"{source}: column {column!r} row {row}: {table[column].tolist()[row]!r} is not a number")
    return values.to_numpy(dtype=float)


def _check_finite(columns: dict[str, np.ndarray], source: str) -> None:
    """Refuse ±inf in any column (an empty cell, NaN, is a missing sample; inf is not a measurement)."""
    for column, values in columns.items():
        infinite = np.flatnonzero(np.isinf(values))
        if infinite.size:
            row = int(infinite[0])
            at = f" (time_s = {columns['time_s'][row]:.9g})" if column != "time_s" else ""
            raise LogError(f"{source}: column {column!r} has {values[row]:g} at row {row}{at}; an infinite value is "
                           "not a measurement (leave the cell empty for a missing sample)")


def _flag(table: pd.DataFrame, column: str, source: str) -> np.ndarray:
    if column not in table.columns:
        return np.zeros(len(table), dtype=bool)
    values = table[column]
    ok = values.isna() | values.isin([0, 1, True, False])
    if not ok.all():
        row = int(np.flatnonzero(~ok.to_numpy())[0])
        raise LogError(f"{source}: column {column!r} row {row}: {values.tolist()[row]!r} is not 0/1")
    return values.fillna(0).astype(bool).to_numpy()


def _check_range(column: str, values: np.ndarray, low: float, high: float, why: str, source: str) -> None:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return
    p1, p99 = np.percentile(finite, [1.0, 99.0])
    if p1 < low or p99 > high:
        raise LogError(f"{source}: column {column!r}: 1st-99th percentile {p1:.4g} to {p99:.4g} is outside "
                       f"[{low:g}, {high:g}]: {why}")


def _check_time(time_s: np.ndarray, source: str) -> None:
    if not np.isfinite(time_s).all():
        row = int(np.flatnonzero(~np.isfinite(time_s))[0])
        raise LogError(f"{source}: column 'time_s' row {row}: {time_s[row]:g} (every row needs a finite time)")
    steps = np.diff(time_s)
    if (steps <= 0).any():
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise LogError(f"{source}: column 'time_s' is not strictly increasing at row {row} "
                       f"({time_s[row]:.9g} after {time_s[row - 1]:.9g}); sort the log by time and drop repeated "
                       "samples")


def segment_starts(time_s: np.ndarray, max_gap_s: float) -> np.ndarray:
    """True at the first row and at every row more than ``max_gap_s`` after the previous one."""
    return np.r_[True, np.round(np.diff(time_s), TIME_DIGITS) > max_gap_s]


def slope_from_altitude(time_s: np.ndarray, speed_mps: np.ndarray, altitude_m: np.ndarray,
                        window_m: float) -> np.ndarray:
    """Slope reference β = asin(Δh/Δs) in degrees, over ``window_m`` of road centred on each sample.

    s = ∫v dt by the trapezoidal rule (missing speeds count as 0); h is
    interpolated linearly in s over the samples where s has advanced and h is
    known; the window [s − W/2, s + W/2] is clipped to the road driven; NaN
    where less than W/2 of road lies inside it.
    """
    speed = np.nan_to_num(speed_mps, nan=0.0)
    s = np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(time_s))]
    known = np.isfinite(altitude_m)
    s_known, h_known = s[known], altitude_m[known]
    advancing = np.diff(s_known, prepend=-np.inf) > 0  # (empty when no altitude is known)
    s_known, h_known = s_known[advancing], h_known[advancing]
    if s_known.size < 2:
        return np.full(time_s.shape, np.nan)
    lower = np.clip(s - window_m / 2, s_known[0], s_known[-1])
    upper = np.clip(s + window_m / 2, s_known[0], s_known[-1])
    span = upper - lower
    with np.errstate(invalid="ignore", divide="ignore"):
        sin_slope = (np.interp(upper, s_known, h_known) - np.interp(lower, s_known, h_known)) / span
    return np.where(span >= window_m / 2, np.degrees(np.arcsin(np.clip(sin_slope, -1.0, 1.0))), np.nan)


def _has(table: pd.DataFrame, limit: int = 12) -> str:
    names = [str(c) for c in table.columns]
    return ", ".join(names[:limit]) + (f", … ({len(names)} columns)" if len(names) > limit else "")


def _check_layout(table: pd.DataFrame, source: str) -> bool:
    """Refuse a log without rows or without the required columns; True when it gives the engine torque."""
    needed = (f"a log needs {', '.join(REQUIRED_COLUMNS)} and either engine_torque_nm with gear_ratio "
              "or traction_force_n")
    if table.empty:
        raise LogError(f"{source}: the log has no rows, only the header ({_has(table) or 'no columns'}); {needed}")
    missing = [c for c in REQUIRED_COLUMNS if c not in table.columns]
    has_torque, has_force = "engine_torque_nm" in table.columns, "traction_force_n" in table.columns
    if missing:
        raise LogError(f"{source}: missing column(s) {missing} ({needed}); the log has: {_has(table)}")
    if has_torque == has_force:
        raise LogError(f"{source}: give either engine_torque_nm (with gear_ratio) or traction_force_n, "
                       f"{'not both' if has_torque else 'found neither'} ({needed})")
    if has_torque and "gear_ratio" not in table.columns:
        raise LogError(f"{source}: column engine_torque_nm needs the column gear_ratio ({needed})")
    if len(table) < 2:
        raise LogError(f"{source}: the log has a single row; the estimators need at least two samples")
    return has_torque


def _checked_columns(table: pd.DataFrame, vehicle: VehicleFile, source: str) -> dict[str, np.ndarray]:
    """The numeric columns of the log as float arrays, after the type, finiteness, time and unit checks."""
    columns = {c: _numeric(table, c, source) for c in NUMERIC_COLUMNS if c in table.columns}
    _check_time(columns["time_s"], source)
    _check_finite(columns, source)
    for column, (low, high, why) in RANGE_CHECKS.items():
        if column in columns:
            _check_range(column, columns[column], low, high, why, source)
    if "engine_torque_nm" in columns:
        brake = vehicle.engine_brake_torque_nm
        _check_range("engine_torque_nm", columns["engine_torque_nm"], -2.0 * brake, np.inf,
                     f"torque below twice the engine-brake torque engine_brake_torque_nm = {brake:g} N·m "
                     f"({vehicle.source}) looks like a flipped sign (drive torque is positive)", source)
    return columns


def read_vehicle_log(path: str | Path, vehicle: VehicleFile, max_gap_s: float | None = None,
                     altitude_window_m: float = 50.0) -> VehicleLog:
    """Read and check a log (module docstring) and turn it into frame signals.

    Raises
    ------
    FileNotFoundError
        No such file.
    LogError
        An unreadable or empty file, a log without rows, a missing required
        column, a value that is not a number or infinite, a time that is
        missing or not strictly increasing, a unit range violated.
    """
    table = read_table(path)
    source = str(path)
    has_torque = _check_layout(table, source)
    columns = _checked_columns(table, vehicle, source)
    time_s, speed = columns["time_s"], columns["speed_mps"]
    intervals = np.round(np.diff(time_s), TIME_DIGITS)
    max_gap_s = GAP_FACTOR * float(np.median(intervals)) if max_gap_s is None else max_gap_s
    starts = segment_starts(time_s, max_gap_s)
    accel_given = "accel_mps2" in columns
    n = len(time_s)
    nan = np.full(n, np.nan)
    signals = {
        "engine_torque_Nm": columns["engine_torque_nm"] if has_torque else columns["traction_force_n"],
        "engine_speed_rpm": nan,
        "gear_ratio": columns["gear_ratio"] if has_torque else np.ones(n),
        "wheel_speed_mps": speed,
        "accel_long_mps2": columns["accel_mps2"] if accel_given else nan,
        "yaw_rate_radps": columns.get("yaw_rate_radps", nan),
        "steering_angle_rad": columns.get("steer_angle_rad", nan),
        **{name: columns[name] for name in SIGNAL_COLUMNS if name in columns},
        **{name: _flag(table, name, source) for name in FLAG_COLUMNS},
    }
    slope_reference, slope_ref = None, None
    if "slope_ref_deg" in columns:
        slope_reference, slope_ref = "slope_ref_deg", columns["slope_ref_deg"]
    elif "altitude_m" in columns:
        slope_reference = "altitude_m"
        slope_ref = slope_from_altitude(time_s, speed, columns["altitude_m"], altitude_window_m)
    return VehicleLog(source, time_s, signals, not has_torque, accel_given, starts, columns.get("mass_ref_kg"),
                      slope_ref, slope_reference)
