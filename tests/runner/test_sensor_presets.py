"""Sensor presets give exactly their channels; the lateral accelerometer and GNSS follow their configuration."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimators.frame import MAP_SIGNALS, SIGNALS
from runner.experiment.schema import ExperimentError, parse_experiment
from runner.truck.lateral import LateralModel
from runner.truck.plant import TruckPlant
from runner.truck.sensor_config import PRESETS, SensorConfig
from runner.truck.sensors import SensorSuite
from sumo_net.trucks import RIGID_6T, TRACTOR_40T

DT = 0.1
STANDARD = ("engine_torque_Nm", "engine_speed_rpm", "gear_ratio", "wheel_speed_mps", "accel_long_mps2",
            "yaw_rate_radps", "steering_angle_rad")
CAN = ("engine_torque_Nm", "engine_speed_rpm", "gear_ratio", "wheel_speed_mps")
#: The channels each preset promises.
PROMISED = {"standard": STANDARD, "can_only": CAN, "perfect": STANDARD, "paperlike": STANDARD,
            "premium": (*STANDARD, "lat_accel_mps2", "gnss_speed_mps", "gnss_altitude_m")}


def drive(config: SensorConfig, n: int = 4, steps: int = 50, seed: int = 3, radius: float = 200.0):
    """Frames of ``n`` trucks at 15 m/s in a steady left turn on a 2 % grade; also the lateral truth."""
    trucks = [RIGID_6T if i % 2 else TRACTOR_40T for i in range(n)]
    loads = np.array([0.3 * t.max_payload_kg for t in trucks])
    lateral = LateralModel(n)
    plant = TruckPlant(n, lateral=lateral)
    sensors = SensorSuite(n, config, seed)
    slots, active = np.arange(n), np.ones(n, bool)
    plant.assign(slots, trucks, loads, np.full(n, 15.0))
    lateral.assign(slots, trucks, loads)
    sensors.assign(slots, [f"truck_{i}" for i in range(n)], trucks)
    slope = np.full(n, math.atan(0.02))
    frames, truth = [], []
    for k in range(steps):
        yaw = lateral.yaw_rate(DT, active, np.full(n, (90.0 - math.degrees(15.0 / radius * DT * k)) % 360.0))
        state, lat = plant.step(DT, active, np.full(n, 15.0), slope, yaw)
        frames.append(sensors.read(k * DT, DT, active, state, lat, slope, np.full(n, 100.0 + k)))
        truth.append((state, lat))
    return frames, truth


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_each_preset_gives_exactly_the_channels_it_promises(preset):
    frames, _ = drive(PRESETS[preset])
    assert set(PROMISED) == set(PRESETS)
    assert PRESETS[preset].frame_signals() == set(PROMISED[preset])
    assert PRESETS[preset].frame_signals(grade_map=True) == {*PROMISED[preset], *MAP_SIGNALS}
    for name in SIGNALS:
        values = np.array([getattr(f, name) for f in frames[1:]])
        if name in PROMISED[preset]:
            assert np.isfinite(values).any(axis=0).all(), f"{preset}: {name} missing"
        else:
            assert np.isnan(values).all(), f"{preset}: {name} present"


def test_premium_gnss_fixes_come_at_the_configured_rate():
    frames, _ = drive(PRESETS["premium"], steps=100)
    fixes = np.array([np.isfinite(f.gnss_altitude_m) for f in frames])
    every = round(1.0 / (PRESETS["premium"].gnss_rate_hz * DT))
    assert every == 2
    np.testing.assert_array_equal(fixes, (np.arange(100) % every == 0)[:, None] & np.ones((1, 4), bool))
    np.testing.assert_array_equal(fixes, np.array([np.isfinite(f.gnss_speed_mps) for f in frames]))


def test_lateral_accelerometer_bias_and_noise_match_the_configuration():
    config = dataclasses.replace(PRESETS["premium"], lat_accel_bias_std_mps2=0.05, lat_accel_noise_mps2=0.03)
    frames, truth = drive(config, n=300, steps=200)
    error = np.array([f.lat_accel_mps2 - lat.lateral_accel_mps2 for f, (_, lat) in zip(frames, truth)])
    bias = error.mean(axis=0)
    assert bias.std() == pytest.approx(0.05, rel=0.15)
    assert (error - bias).std() == pytest.approx(0.03 * math.sqrt(199 / 200), rel=0.05)


def test_gnss_speed_noise_and_altitude_drift_match_the_configuration():
    config = dataclasses.replace(PRESETS["premium"], gnss_altitude_jump_rate_per_h=0.0)
    frames, truth = drive(config, n=400, steps=1200)
    fix = slice(0, None, 2)
    speed_error = np.array([f.gnss_speed_mps - s.speed_mps * math.cos(math.atan(0.02))
                            for f, (s, _) in zip(frames, truth)])[fix]
    assert speed_error.std() == pytest.approx(config.gnss_speed_noise_mps, rel=0.05)
    altitude_error = np.array([f.gnss_altitude_m - (100.0 + k) for k, f in enumerate(frames)])[fix]
    drift = altitude_error  # the white jitter (0.5 m) adds 0.5² to the drift's 3² variance
    expected = math.hypot(config.gnss_altitude_drift_std_m, config.gnss_altitude_noise_m)
    for row in (0, 300, 599):
        assert drift[row].std() == pytest.approx(expected, rel=0.12)
    lag_s = 60.0
    lag = int(lag_s / (2 * DT))
    correlation = np.mean([np.corrcoef(drift[k], drift[k + lag])[0, 1] for k in range(0, 600 - lag, 50)])
    stationary = config.gnss_altitude_drift_std_m**2 / expected**2
    assert correlation == pytest.approx(stationary * math.exp(-lag_s / config.gnss_altitude_drift_time_s), abs=0.05)


def test_gnss_altitude_jumps_come_at_the_configured_rate():
    config = dataclasses.replace(PRESETS["premium"], gnss_altitude_jump_rate_per_h=360.0, gnss_altitude_jump_std_m=5.0)
    n, steps = 200, 600
    sensors = SensorSuite(n, config, 11)
    sensors.assign(np.arange(n), [f"t{i}" for i in range(n)], [RIGID_6T] * n)
    gnss, active = sensors.gnss_, np.ones(n, bool)
    decay = math.exp(-2 * DT / config.gnss_altitude_jump_time_s)
    jumps, sizes = 0, []
    for k in range(steps):
        before = gnss.jump_m_.copy()
        gnss.read(DT, active, sensors.key_, np.full(n, k, dtype=np.uint64), np.full(n, 15.0), np.zeros(n), np.zeros(n))
        if k % 2 == 0:
            step = gnss.jump_m_ - decay * before
            jumps += int((np.abs(step) > 1e-12).sum())
            sizes.extend(step[np.abs(step) > 1e-12])
    expected = n * (steps // 2) * 360.0 * 2 * DT / 3600.0
    assert jumps == pytest.approx(expected, rel=0.15)
    assert np.std(sizes) == pytest.approx(5.0, rel=0.15)


def test_explicit_keys_override_the_preset_and_bad_presets_are_named():
    config = SensorConfig.from_dict({"preset": "can_only", "yaw_rate_sensor": True})
    assert not config.accelerometer and config.yaw_rate_sensor
    with pytest.raises(ExperimentError, match=r"exp\.toml: \[sensors\]: preset = 'luxury'.*can_only"):
        parse_experiment({"sensors": {"preset": "luxury"}}, "exp.toml", None)
    with pytest.raises(ExperimentError, match=r"exp\.toml: \[sensors\].*gnss_rate_hz.*0"):
        parse_experiment({"sensors": {"preset": "premium", "gnss_rate_hz": 0.0}}, "exp.toml", None)
