"""Sensor synthesis: truth under perfect sensors, configured error statistics, seeding, validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimators.frame import SIGNALS
from runner.truck.lateral import LateralModel
from estimators.vehicle_dynamics import GRAVITY
from runner.truck.plant import TruckPlant
from runner.truck.sensor_config import CHANNEL_SWITCHES, POSITIVE_FIELDS, SensorConfig
from runner.truck.sensors import SensorSuite
from sumo_net.trucks import RIGID_6T, TRACTOR_40T

DT = 0.1


class Rig:
    """Real plant + lateral model + sensors for ``n`` trucks."""

    def __init__(self, config, n, trucks=None, speed=15.0, seed=7, ids=None):
        self.trucks = trucks or [TRACTOR_40T if i % 2 else RIGID_6T for i in range(n)]
        self.loads = np.array([0.5 * t.max_payload_kg for t in self.trucks])
        self.lateral = LateralModel(n)
        self.plant = TruckPlant(n, lateral=self.lateral)
        self.sensors = SensorSuite(n, config, seed)
        slots = np.arange(n)
        self.plant.assign(slots, self.trucks, self.loads, np.full(n, speed))
        self.lateral.assign(slots, self.trucks, self.loads)
        self.sensors.assign(slots, ids or [f"truck{i}" for i in range(n)], self.trucks)
        self.active = np.ones(n, dtype=bool)
        self.t = 0.0

    def step(self, wish, slope, angle_deg):
        yaw_rate = self.lateral.yaw_rate(DT, self.active, angle_deg)
        plant, lateral = self.plant.step(DT, self.active, wish, slope, yaw_rate)
        self.t += DT
        return plant, lateral, self.sensors.read(self.t, DT, self.active, plant, lateral, slope)


def test_perfect_sensors_report_the_truth_in_accelerating_turns():
    rig = Rig(SensorConfig.perfect(), 2, speed=2.0)
    slope = np.arctan(np.array([0.04, -0.02]))
    seen_shift = False
    for k in range(400):
        angle = np.array([(3.0 * k) % 360.0, 90.0 - 1.5 * k])
        plant, lateral, frame = rig.step(rig.plant.speed_mps_ + 0.08, slope, angle)
        np.testing.assert_array_equal(frame.engine_torque_Nm, plant.engine_torque_Nm)
        np.testing.assert_array_equal(frame.engine_speed_rpm, plant.engine_speed_rpm)
        np.testing.assert_array_equal(frame.gear_ratio, np.where(plant.shifting, np.nan, plant.gear_ratio))
        np.testing.assert_array_equal(frame.wheel_speed_mps, plant.speed_mps)
        expected = plant.accel_mps2 - lateral.lateral_velocity_mps * lateral.yaw_rate_radps + GRAVITY * np.sin(slope)
        np.testing.assert_allclose(frame.accel_long_mps2, expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(frame.yaw_rate_radps, lateral.yaw_rate_radps)
        np.testing.assert_array_equal(frame.steering_angle_rad, lateral.steering_angle_rad)
        np.testing.assert_array_equal(frame.shifting, plant.shifting)
        np.testing.assert_array_equal(frame.brake, plant.brake)
        seen_shift |= bool(frame.shifting.any())
    assert seen_shift and np.all(np.abs(lateral.yaw_rate_radps) > 0.2)


def test_accelerometer_reads_g_sin_beta_at_standstill_on_a_grade_even_with_chassis_pitch():
    config = dataclasses.replace(SensorConfig.perfect(), chassis_pitch=True)
    rig = Rig(config, 2, speed=0.0)
    slope = np.arctan(np.array([0.07, -0.05]))
    for _ in range(20):
        plant, _, frame = rig.step(np.zeros(2), slope, np.full(2, 45.0))
    assert np.all(plant.speed_mps == 0.0)
    np.testing.assert_allclose(frame.accel_long_mps2, GRAVITY * np.sin(slope), rtol=1e-12)


def test_chassis_pitch_adds_g_times_pitch_under_acceleration():
    config = dataclasses.replace(SensorConfig.perfect(), chassis_pitch=True)
    rig = Rig(config, 1, trucks=[RIGID_6T], speed=5.0)
    plant, lateral, frame = rig.step(np.full(1, 5.0 + 0.1), np.zeros(1), np.zeros(1))
    theta = RIGID_6T.pitch_stiffness_rad_per_mps2 * plant.accel_mps2[0]
    assert frame.accel_long_mps2[0] == pytest.approx(plant.accel_mps2[0] * math.cos(theta) + GRAVITY * math.sin(theta))


NOISE_CONFIG = dataclasses.replace(
    SensorConfig(), torque_resolution_rel=0.0, engine_speed_resolution_rpm=0.0, wheel_speed_resolution_mps=0.0,
    torque_gain_bias_limit=1.0, chassis_pitch=False)


@pytest.fixture(scope="module")
def noisy_readings():
    """400 samples of 300 trucks at constant speed on a constant 2 % grade, driving straight."""
    n, samples = 300, 400
    rig = Rig(NOISE_CONFIG, n)
    slope = np.full(n, math.atan(0.02))
    for _ in range(20):  # settle to constant speed
        plant, lateral, _ = rig.step(np.full(n, 15.0), slope, np.full(n, 30.0))
    rig.sensors.sample_[:] = 0
    frames = []
    for _ in range(samples):
        plant, lateral, frame = rig.step(np.full(n, 15.0), slope, np.full(n, 30.0))
        frames.append(frame)
    stack = {name: np.array([getattr(f, name) for f in frames]) for name in SIGNALS}
    return rig, plant, lateral, slope, stack


def check_noise(errors, per_truck_bias, sigma, n_samples):
    """Per-truck means equal the drawn biases and the pooled std the configured σ, within sampling error."""
    means = errors.mean(axis=0)
    assert np.all(np.abs(means - per_truck_bias) < 5 * sigma / math.sqrt(n_samples) + 1e-12)
    pooled = (errors - means).std() * math.sqrt(n_samples / (n_samples - 1))
    assert pooled == pytest.approx(sigma, rel=0.02)


def test_noise_statistics_match_the_configuration(noisy_readings):
    rig, plant, lateral, slope, stack = noisy_readings
    c, s = NOISE_CONFIG, rig.sensors
    n_samples = stack["engine_torque_Nm"].shape[0]
    torque = plant.engine_torque_Nm
    assert np.all(torque > 100) and not plant.shifting.any()
    check_noise(stack["engine_torque_Nm"] / torque - 1.0, s.torque_gain_bias_, c.torque_noise_rel, n_samples)
    check_noise(stack["engine_speed_rpm"] - plant.engine_speed_rpm, 0.0, c.engine_speed_noise_rpm, n_samples)
    check_noise(stack["wheel_speed_mps"] - plant.speed_mps, s.wheel_scale_error_ * plant.speed_mps,
                c.wheel_speed_noise_mps, n_samples)
    tilt = s.accel_misalignment_rad_
    accel_offset = (GRAVITY * np.sin(slope) * np.cos(tilt) + GRAVITY * np.cos(slope) * np.sin(tilt)
                    + s.accel_bias_mps2_ - GRAVITY * np.sin(slope))
    check_noise(stack["accel_long_mps2"] - GRAVITY * np.sin(slope), accel_offset, c.accel_noise_mps2, n_samples)
    check_noise(stack["yaw_rate_radps"], s.yaw_rate_bias_radps_, math.radians(c.yaw_rate_noise_degps), n_samples)
    check_noise(stack["steering_angle_rad"] - lateral.steering_angle_rad, s.steering_offset_rad_,
                math.radians(c.steering_noise_deg), n_samples)


def test_per_trip_constants_follow_their_distributions(noisy_readings):
    s, c = noisy_readings[0].sensors, NOISE_CONFIG
    n = s.n_slots
    for values, std in ((s.torque_gain_bias_, c.torque_gain_bias_std), (s.accel_bias_mps2_, c.accel_bias_std_mps2),
                        (s.accel_misalignment_rad_, math.radians(c.accel_misalignment_std_deg))):
        assert abs(values.mean()) < 4 * std / math.sqrt(n)
        assert values.std() == pytest.approx(std, rel=0.2)
    for values, half_width in ((s.wheel_scale_error_, c.wheel_scale_error_max),
                               (s.yaw_rate_bias_radps_, math.radians(c.yaw_rate_bias_max_degps)),
                               (s.steering_offset_rad_, math.radians(c.steering_offset_max_deg))):
        assert np.all(np.abs(values) <= half_width)
        assert values.std() == pytest.approx(half_width / math.sqrt(3), rel=0.2)


def test_noise_channels_are_uncorrelated(noisy_readings):
    _, _, _, _, stack = noisy_readings
    residuals = [(stack[name] - stack[name].mean(axis=0)).ravel()
                 for name in ("engine_torque_Nm", "engine_speed_rpm", "wheel_speed_mps", "accel_long_mps2",
                              "yaw_rate_radps", "steering_angle_rad")]
    corr = np.corrcoef(residuals)
    assert np.all(np.abs(corr[~np.eye(6, dtype=bool)]) < 0.02)


def test_torque_gain_bias_is_clipped():
    config = dataclasses.replace(SensorConfig.perfect(), torque_gain_bias_std=0.5, torque_gain_bias_limit=0.1)
    suite = SensorSuite(200, config, seed=1)
    suite.assign(np.arange(200), [f"t{i}" for i in range(200)], [RIGID_6T] * 200)
    assert np.abs(suite.torque_gain_bias_).max() == pytest.approx(0.1)


def test_resolutions_quantise_the_readings():
    rig = Rig(SensorConfig(), 20)
    for _ in range(30):
        plant, _, frame = rig.step(rig.plant.speed_mps_ + 0.05, np.full(20, 0.02), np.zeros(20))
    t_ref = np.array([max(t for _, t in truck.engine_torque_curve) for truck in rig.trucks])
    steps = frame.engine_torque_Nm / (0.01 * t_ref)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    np.testing.assert_allclose(frame.engine_speed_rpm / 0.125, np.round(frame.engine_speed_rpm / 0.125), atol=1e-6)
    np.testing.assert_allclose(frame.wheel_speed_mps / 0.01, np.round(frame.wheel_speed_mps / 0.01), atol=1e-6)


def test_torque_latency_interpolates_the_true_torque_history():
    config = dataclasses.replace(SensorConfig.perfect(), torque_latency_s=0.13)
    rig = Rig(config, 1, trucks=[RIGID_6T], speed=10.0)
    truth, reported = [], []
    for k in range(40):
        plant, _, frame = rig.step(np.full(1, 10.0 + (0.1 if k >= 20 else 0.0)), np.zeros(1), np.zeros(1))
        truth.append(plant.engine_torque_Nm[0])
        reported.append(frame.engine_torque_Nm[0])
    truth, reported = np.array(truth), np.array(reported)
    expected = 0.7 * truth[1:-1] + 0.3 * truth[:-2]  # τ/Δt = 1.3: one step back plus 30 % of the next
    np.testing.assert_allclose(reported[2:], expected, rtol=1e-12)
    assert reported[0] == truth[0]


def test_wheel_speed_is_invalid_at_crawl_speed():
    rig = Rig(SensorConfig(), 2, speed=np.array([1.0, 5.0]))
    _, _, frame = rig.step(np.array([1.0, 5.0]), np.zeros(2), np.zeros(2))
    assert np.isnan(frame.wheel_speed_mps[0]) and np.isfinite(frame.wheel_speed_mps[1])


def test_a_trucks_readings_do_not_depend_on_its_slot_or_other_trucks():
    one = Rig(SensorConfig(), 1, trucks=[TRACTOR_40T], ids=["lorry-7"])
    three = Rig(SensorConfig(), 3, trucks=[RIGID_6T, RIGID_6T, TRACTOR_40T], ids=["a", "b", "lorry-7"])
    for _ in range(50):
        _, _, f1 = one.step(np.full(1, 15.0), np.full(1, 0.01), np.zeros(1))
        _, _, f3 = three.step(np.full(3, 15.0), np.full(3, 0.01), np.zeros(3))
        for name in SIGNALS:
            np.testing.assert_array_equal(getattr(f1, name)[0], getattr(f3, name)[2], err_msg=name)
    other_seed = Rig(SensorConfig(), 1, trucks=[TRACTOR_40T], ids=["lorry-7"], seed=8)
    _, _, f_other = other_seed.step(np.full(1, 15.0), np.full(1, 0.01), np.zeros(1))
    assert f_other.accel_long_mps2[0] != f1.accel_long_mps2[0]


def test_inactive_slots_read_nan_and_keep_their_counters():
    rig = Rig(SensorConfig(), 2)
    rig.active = np.array([True, False])
    _, _, frame = rig.step(np.full(2, 15.0), np.zeros(2), np.zeros(2))
    assert all(np.isnan(getattr(frame, name)[1]) for name in SIGNALS)
    assert not frame.brake[1] and not frame.shifting[1]
    np.testing.assert_array_equal(rig.sensors.sample_, [1, 0])


def test_config_from_dict_validates_keys_and_values():
    config = SensorConfig.from_dict({"accel_noise_mps2": 0.05, "chassis_pitch": False})
    assert config.accel_noise_mps2 == 0.05 and config.chassis_pitch is False
    with pytest.raises(ValueError, match=r"\[sensors\].*'accel_nosie'.*0\.05"):
        SensorConfig.from_dict({"accel_nosie": 0.05})
    with pytest.raises(ValueError, match=r"'torque_noise_rel'.*-0\.01"):
        SensorConfig.from_dict({"torque_noise_rel": -0.01}, source="exp.toml [sensors]")
    with pytest.raises(ValueError, match="chassis_pitch"):
        SensorConfig.from_dict({"chassis_pitch": 1})
    with pytest.raises(ValueError, match="wheel_speed_min_mps"):
        SensorConfig.from_dict({"wheel_speed_min_mps": "fast"})
    perfect = SensorConfig.perfect()
    errors = [f.name for f in dataclasses.fields(perfect) if f.name not in CHANNEL_SWITCHES + POSITIVE_FIELDS]
    assert len(errors) > 20 and all(getattr(perfect, name) in (0.0, False) for name in errors)
