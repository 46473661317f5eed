"""Sensor error levels (the experiment file's ``[sensors]`` table) and the named sensor sets.

``[sensors] preset = NAME`` starts from one of :data:`PRESETS`; explicit keys
override it.  The presets:

* ``standard`` (the default): CAN engine torque, engine speed, gear, wheel
  speed, brake and shift flags, a longitudinal accelerometer, a yaw-rate
  sensor and a steering-angle sensor, with the error levels of
  :class:`SensorConfig`'s defaults.
* ``can_only``: what every truck's CAN bus carries, and no more: engine
  torque, engine speed, gear, wheel speed, brake and shifting.  No
  accelerometer, yaw rate or steering angle (their signals are NaN).
* ``premium``: ``standard`` plus a lateral accelerometer and a GNSS receiver
  (speed over ground and altitude).
* ``perfect``: the ``standard`` channels with every error zero (readings equal
  the truth; wheel speed valid at any speed; no chassis pitch).
* ``paperlike``: near-perfect sensors as a HIL simulation hands them to the
  estimators (Liu 2025's set-up): small white noise only.

GNSS error levels follow a u-blox NEO-M8-class receiver (data sheet
UBX-15031086: velocity accuracy 0.05 m/s, horizontal position 2.5 m CEP,
navigation rate up to 10 Hz); its vertical error, not specified there, is
taken as 1.5-2 times the horizontal one, slowly varying (multipath and
atmosphere change over minutes), with white jitter and occasional jumps
(changes of the satellite set): see :mod:`runner.truck.gnss`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

from estimators.frame import MAP_SIGNALS


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors a truck has and the error level of each (units in the names; 'rel' = fraction).

    Attributes
    ----------
    torque_gain_bias_std, torque_gain_bias_limit : float
        σ_g and clip ±g_max of the per-truck CAN torque gain error.
    torque_noise_rel : float
        σ_T, white noise as a fraction of the (delayed true) torque.
    torque_resolution_rel : float
        ρ_T, resolution as a fraction of the reference (peak) torque.
    torque_latency_s : float
        τ, delay of the CAN torque.
    engine_speed_noise_rpm, engine_speed_resolution_rpm : float
        σ_n, ρ_n.
    wheel_scale_error_max : float
        ε_max, half-width of the uniform per-truck tyre-radius scale error.
    wheel_speed_noise_mps, wheel_speed_resolution_mps : float
        σ_v, ρ_v.
    wheel_speed_min_mps : float
        v_min, below which the wheel speed is NaN.
    accelerometer : bool
        The truck has a longitudinal accelerometer (else ``accel_long_mps2`` is NaN).
    accel_bias_std_mps2, accel_noise_mps2 : float
        σ_b (per trip), σ_a.
    accel_misalignment_std_deg : float
        σ_m, per-truck mounting pitch misalignment.
    chassis_pitch : bool
        Add the chassis pitch k_p·v̇_x to the accelerometer axis.
    yaw_rate_sensor, steering_sensor : bool
        The truck has a yaw-rate / steering-angle sensor (else NaN).
    yaw_rate_noise_degps, yaw_rate_bias_max_degps : float
        σ_r, b_max (per trip; configured in °/s, reported in rad/s).
    steering_noise_deg, steering_offset_max_deg : float
        σ_δ, o_max (per truck) of the road-wheel angle.
    lateral_accelerometer : bool
        The truck has a lateral accelerometer (``lat_accel_mps2``).
    lat_accel_bias_std_mps2, lat_accel_noise_mps2 : float
        Its bias σ (per trip) and white noise σ.
    gnss : bool
        The truck has a GNSS receiver (``gnss_speed_mps``, ``gnss_altitude_m``).
    gnss_rate_hz : float
        Fixes per second; between fixes the GNSS signals are NaN.
    gnss_speed_noise_mps : float
        White noise of the speed over ground.
    gnss_altitude_noise_m : float
        White jitter of the altitude.
    gnss_altitude_drift_std_m, gnss_altitude_drift_time_s : float
        Stationary σ and correlation time of the slowly varying altitude error.
    gnss_altitude_jump_rate_per_h, gnss_altitude_jump_std_m, gnss_altitude_jump_time_s : float
        Altitude jumps: events per hour, σ of a jump, time the jump takes to fade.
    """

    torque_gain_bias_std: float = 0.04
    torque_gain_bias_limit: float = 0.10
    torque_noise_rel: float = 0.015
    torque_resolution_rel: float = 0.01
    torque_latency_s: float = 0.02
    engine_speed_noise_rpm: float = 2.0
    engine_speed_resolution_rpm: float = 0.125
    wheel_scale_error_max: float = 0.02
    wheel_speed_noise_mps: float = 0.02
    wheel_speed_resolution_mps: float = 0.01
    wheel_speed_min_mps: float = 1.5
    accelerometer: bool = True
    accel_bias_std_mps2: float = 0.05
    accel_noise_mps2: float = 0.03
    accel_misalignment_std_deg: float = 0.3
    chassis_pitch: bool = True
    yaw_rate_sensor: bool = True
    yaw_rate_noise_degps: float = 0.15
    yaw_rate_bias_max_degps: float = 0.5
    steering_sensor: bool = True
    steering_noise_deg: float = 0.05
    steering_offset_max_deg: float = 0.1
    lateral_accelerometer: bool = False
    lat_accel_bias_std_mps2: float = 0.05
    lat_accel_noise_mps2: float = 0.03
    gnss: bool = False
    gnss_rate_hz: float = 5.0
    gnss_speed_noise_mps: float = 0.05
    gnss_altitude_noise_m: float = 0.5
    gnss_altitude_drift_std_m: float = 3.0
    gnss_altitude_drift_time_s: float = 300.0
    gnss_altitude_jump_rate_per_h: float = 2.0
    gnss_altitude_jump_std_m: float = 5.0
    gnss_altitude_jump_time_s: float = 60.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type in (bool, "bool"):
                if not isinstance(value, bool):
                    raise ValueError(f"sensor config: '{f.name}' must be true or false, got {value!r}")
            elif (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                  or value < 0):
                raise ValueError(f"sensor config: '{f.name}' must be a finite number >= 0, got {value!r}")
        for name in POSITIVE_FIELDS:
            if not getattr(self, name) > 0:
                raise ValueError(f"sensor config: '{name}' must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def from_dict(cls, table: dict, source: str = "[sensors]") -> SensorConfig:
        """Build from the experiment's ``[sensors]`` table: its ``preset`` (default "standard"), then its keys.

        Raises
        ------
        ValueError
            Unknown preset or key, or a value that is not a number >= 0 (a
            bool for the switches); the message names ``source``, the key and the value.
        """
        table = dict(table)
        preset = table.pop("preset", "standard")
        if not isinstance(preset, str) or preset not in PRESETS:
            raise ValueError(f"{source}: preset = {preset!r} is not a sensor preset (known: {', '.join(PRESETS)})")
        known = {f.name for f in fields(cls)}
        for key, value in table.items():
            if key not in known:
                raise ValueError(f"{source}: unknown sensor key {key!r} (= {value!r}); known keys: preset, "
                                 f"{', '.join(sorted(known))}")
        try:
            return dataclasses.replace(PRESETS[preset], **table)
        except ValueError as err:
            raise ValueError(f"{source}: {err}") from None

    def frame_signals(self, grade_map: bool = False) -> frozenset[str]:
        """The frame signals (:data:`estimators.frame.SIGNALS`) a run with this sensor set gives the estimators.

        The CAN signals (:data:`CAN_SIGNALS`) always; each sensor's own signals
        (:data:`SWITCHED_SIGNALS`) where its switch is on; the grade map's
        (:data:`estimators.frame.MAP_SIGNALS`) with ``grade_map``.  The others
        read NaN in every frame, so no estimate may rest on them.
        """
        switched = (signal for switch, signals in SWITCHED_SIGNALS.items() if getattr(self, switch)
                    for signal in signals)
        return frozenset((*CAN_SIGNALS, *switched, *(MAP_SIGNALS if grade_map else ())))

    @classmethod
    def perfect(cls) -> SensorConfig:
        """Every error zero: readings equal the truth (wheel speed valid at any speed, no pitch)."""
        return PRESETS["perfect"]


#: Fields that must be strictly positive (rates and time constants, not error levels).
POSITIVE_FIELDS = ("gnss_rate_hz", "gnss_altitude_drift_time_s", "gnss_altitude_jump_time_s")
#: The frame signals every truck's CAN bus carries.
CAN_SIGNALS = ("engine_torque_Nm", "engine_speed_rpm", "gear_ratio", "wheel_speed_mps")
#: Each switch that says whether a truck has a sensor, and the frame signals that sensor gives.
SWITCHED_SIGNALS: dict[str, tuple[str, ...]] = {
    "accelerometer": ("accel_long_mps2",),
    "yaw_rate_sensor": ("yaw_rate_radps",),
    "steering_sensor": ("steering_angle_rad",),
    "lateral_accelerometer": ("lat_accel_mps2",),
    "gnss": ("gnss_speed_mps", "gnss_altitude_m"),
}
#: The switches that say which sensors a truck has.
CHANNEL_SWITCHES = tuple(SWITCHED_SIGNALS)


def _zero_errors() -> dict[str, object]:
    """Every error level 0 and the chassis pitch off (the switches, rates and time constants stay)."""
    keep = set(CHANNEL_SWITCHES) | set(POSITIVE_FIELDS)
    return {f.name: (False if f.name == "chassis_pitch" else 0.0) for f in fields(SensorConfig) if f.name not in keep}


#: The named sensor sets of ``[sensors] preset`` (module docstring).
PRESETS: dict[str, SensorConfig] = {
    "standard": SensorConfig(),
    "can_only": SensorConfig(accelerometer=False, yaw_rate_sensor=False, steering_sensor=False),
    "premium": SensorConfig(lateral_accelerometer=True, gnss=True),
    "perfect": SensorConfig(**_zero_errors()),
    "paperlike": SensorConfig(**{**_zero_errors(), "torque_noise_rel": 0.005, "wheel_speed_noise_mps": 0.01,
                                 "wheel_speed_min_mps": 0.5, "accel_noise_mps2": 0.01, "yaw_rate_noise_degps": 0.05,
                                 "steering_noise_deg": 0.01}),
}


#: The sensor error sources of ``massgrade budget``: group -> member -> the SensorConfig fields it switches.
#: A source is off when its fields take their ``perfect`` values.  Every error field belongs to exactly one
#: member (a test checks it), so a new error field joins the budget by being listed here.
ERROR_GROUPS: dict[str, dict[str, tuple[str, ...]]] = {
    "torque": {"gain": ("torque_gain_bias_std", "torque_gain_bias_limit"), "noise": ("torque_noise_rel",),
               "resolution": ("torque_resolution_rel",), "latency": ("torque_latency_s",)},
    "engine_speed": {"noise": ("engine_speed_noise_rpm",), "resolution": ("engine_speed_resolution_rpm",)},
    "wheel": {"scale": ("wheel_scale_error_max",), "noise": ("wheel_speed_noise_mps",),
              "resolution": ("wheel_speed_resolution_mps",), "min_speed": ("wheel_speed_min_mps",)},
    "accelerometer": {"bias": ("accel_bias_std_mps2",), "misalignment": ("accel_misalignment_std_deg",),
                      "chassis_pitch": ("chassis_pitch",), "noise": ("accel_noise_mps2",)},
    "yaw_rate": {"bias": ("yaw_rate_bias_max_degps",), "noise": ("yaw_rate_noise_degps",)},
    "steering": {"offset": ("steering_offset_max_deg",), "noise": ("steering_noise_deg",)},
    "lateral_accelerometer": {"bias": ("lat_accel_bias_std_mps2",), "noise": ("lat_accel_noise_mps2",)},
    "gnss": {"speed_noise": ("gnss_speed_noise_mps",),
             "altitude": ("gnss_altitude_noise_m", "gnss_altitude_drift_std_m", "gnss_altitude_jump_rate_per_h",
                          "gnss_altitude_jump_std_m")},
}
#: The channel switch a group's sensor needs (a group without one is always read).
GROUP_CHANNEL = {"accelerometer": "accelerometer", "yaw_rate": "yaw_rate_sensor", "steering": "steering_sensor",
                 "lateral_accelerometer": "lateral_accelerometer", "gnss": "gnss"}
#: Fields no error source switches: the sensor switches, the rates and time constants.
NOT_ERRORS = (*CHANNEL_SWITCHES, *POSITIVE_FIELDS)


def error_source_fields(source: str) -> tuple[str, ...]:
    """The SensorConfig fields of an error source: a group (``"torque"``) or a member (``"torque.gain"``).

    Raises
    ------
    ValueError
        Not a group or member of :data:`ERROR_GROUPS`; the message lists them.
    """
    group, _, member = source.partition(".")
    members = ERROR_GROUPS.get(group, {})
    if member and member in members:
        return members[member]
    if not member and members:
        return tuple(field for fields_ in members.values() for field in fields_)
    known = [name for g, ms in ERROR_GROUPS.items() for name in (g, *(f"{g}.{m}" for m in ms))]
    raise ValueError(f"unknown sensor error source {source!r}; known: {', '.join(known)}")


def with_errors(config: SensorConfig, on: set[str] | frozenset[str]) -> SensorConfig:
    """``config`` with only the error fields named in ``on`` kept, every other error field at its perfect value."""
    perfect = PRESETS["perfect"]
    off = {f.name: getattr(perfect, f.name) for f in fields(SensorConfig)
           if f.name not in NOT_ERRORS and f.name not in on}
    return dataclasses.replace(config, **off)
