"""Synthetic sensor logs with known truth, no SUMO: for tests, examples and the benchmark.

Truth follows the same physics as DESIGN.md: for each truck the speed,
slope and path curvature κ are prescribed functions of time; the
steady-state single-track model gives r_z = v κ, δ = L κ,
v_y = r_z (l_r − v²/(k g)), front lateral force F_yf = m v r_z l_r / L and the
cornering drag F_c = F_yf sin δ; the engine torque is what the longitudinal
balance needs,

.. math::

    m(\\dot v - v_y r_z) = F_t - F_c - \\tfrac12 \\rho C_d A v^2 - m g (f\\cos\\beta + \\sin\\beta),
    \\qquad T = F_t r_e / (i_g i_0 \\eta),

and the accelerometer reads a_sen = v̇ − v_y r_z + g sin β (+ offset, noise).
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

import numpy as np

from estimators.base import GRAVITY
from estimators.frame import FLAGS, SIGNALS, Frame, VehicleParams

Profile = Callable[[np.ndarray], np.ndarray]


@dataclass
class SyntheticLog:
    """Per-step signal arrays of shape (T, N) plus truth; :meth:`frame` gives Frame k."""

    dt_s: float
    vehicle: VehicleParams
    signals: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]

    @property
    def n_steps(self) -> int:
        """Number of time steps T."""
        return self.signals["wheel_speed_mps"].shape[0]

    def frame(self, k: int) -> Frame:
        """The frame of step k (views into the log's arrays)."""
        return Frame(t_s=k * self.dt_s, dt_s=self.dt_s, **{name: self.signals[name][k] for name in
                                                           ("active", *SIGNALS, *FLAGS) if name in self.signals})

    def frames(self):
        """Iterate over all frames."""
        return (self.frame(k) for k in range(self.n_steps))


def paper_truck(n: int, mass_kg: np.ndarray) -> VehicleParams:
    """Liu 2025 Table 1 truck (A ≈ 7 m², C_d ≈ 0.8) with single-track constants, N slots."""
    const = lambda x: np.full(n, float(x))  # noqa: E731
    return VehicleParams(final_drive=const(4.1), driveline_efficiency=const(0.92), wheel_radius_m=const(0.6),
                         drag_area_m2=const(5.6), air_density_kgpm3=const(1.206), rolling_resistance=const(0.0065),
                         mass_true_kg=np.asarray(mass_kg, float) * np.ones(n), wheelbase_m=const(4.2),
                         cog_to_front_axle_m=const(2.0), cornering_coefficient=const(6.0))


def synthesize(vehicle: VehicleParams, duration_s: float, dt_s: float, speed: Profile, slope: Profile,
               curvature: Profile, gear_ratio: float = 3.0, accel_noise_std: float = 0.0,
               speed_noise_std: float = 0.0, torque_noise_rel: float = 0.0, torque_gain_bias: float = 0.0,
               accel_offset_mps2: float = 0.0,
               seed: int = 0) -> SyntheticLog:
    """Build a log. ``speed``, ``slope`` and ``curvature`` map a (T, 1) time column to (T, N) arrays.

    Parameters
    ----------
    vehicle : VehicleParams
        True constants (also what the estimators are told), N slots.
    duration_s, dt_s : float
        Length and step of the log, s.
    speed, slope, curvature : callable
        v(t) in m/s, β(t) in rad, κ(t) in 1/m.
    gear_ratio : float
        Constant transmission ratio i_g.
    accel_noise_std, speed_noise_std, torque_noise_rel : float
        White noise on a_sen (m/s²), on the wheel speed (m/s), and relative on T.
    torque_gain_bias : float
        Relative gain error of the reported torque (CAN torque bias).
    accel_offset_mps2 : float
        Constant accelerometer offset b.
    seed : int
        Seed of the noise.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, dt_s)[:, None]
    n = vehicle.n_slots
    shape = (t.shape[0], n)
    v = np.broadcast_to(speed(t), shape).astype(float)
    beta = np.broadcast_to(slope(t), shape).astype(float)
    kappa = np.broadcast_to(curvature(t), shape).astype(float)
    v_dot = np.gradient(v, dt_s, axis=0)
    m = vehicle.mass_true_kg
    wheelbase, l_rear = vehicle.wheelbase_m, vehicle.wheelbase_m - vehicle.cog_to_front_axle_m
    yaw = v * kappa
    steer = wheelbase * kappa
    v_y = yaw * (l_rear - v**2 / (vehicle.cornering_coefficient * GRAVITY))
    cornering_drag = m * v * yaw * l_rear / wheelbase * np.sin(steer)
    traction = (m * (v_dot - v_y * yaw) + cornering_drag + vehicle.drag_force(v)
                + m * GRAVITY * (vehicle.rolling_resistance * np.cos(beta) + np.sin(beta)))
    ratio = gear_ratio * vehicle.final_drive * vehicle.driveline_efficiency / vehicle.wheel_radius_m
    torque = traction / ratio * (1.0 + torque_gain_bias + torque_noise_rel * rng.standard_normal(shape))
    accel = v_dot - v_y * yaw + GRAVITY * np.sin(beta) + accel_offset_mps2 + accel_noise_std * rng.standard_normal(shape)
    signals = {
        "active": np.ones(shape, bool),
        "engine_torque_Nm": torque,
        "engine_speed_rpm": v / vehicle.wheel_radius_m * gear_ratio * vehicle.final_drive * 60 / (2 * np.pi),
        "gear_ratio": np.full(shape, gear_ratio),
        "wheel_speed_mps": v + speed_noise_std * rng.standard_normal(shape),
        "accel_long_mps2": accel,
        "yaw_rate_radps": yaw,
        "steering_angle_rad": steer,
        "brake": np.zeros(shape, bool),
        "shifting": np.zeros(shape, bool),
    }
    truth = {"speed_mps": v, "slope_rad": beta, "lateral_speed_mps": v_y, "vy_r_mps2": v_y * yaw,
             "cornering_drag_N": cornering_drag}
    return SyntheticLog(dt_s, vehicle, signals, truth)


def coupled_log(n: int = 4, duration_s: float = 120.0, seed: int = 0, **noise) -> SyntheticLog:
    """The paper's coupled road in miniature: straight grades alternating with serpentines every 30 s.

    Trucks differ in speed (8 + 0.7 i m/s, oscillating ±1.5 m/s) and mass
    (6000 + 1000 i kg, modulo 5000); the grade is 5 % · sin(2π t / 90 s); the
    curvature is sin(2π t / 12 s) / 28 m in the second half of every minute.
    Default noise: a_sen 0.02 m/s², wheel speed 0.003 m/s, torque 1 %;
    ``noise`` overrides any keyword of :func:`synthesize`.
    """
    masses = 6000.0 + 1000.0 * np.arange(n) % 5000.0
    offsets = 0.7 * np.arange(n)
    return synthesize(
        paper_truck(n, masses), duration_s, 0.1,
        speed=lambda t: 8.0 + offsets + 1.5 * np.sin(2 * np.pi * t / (20.0 + offsets)),
        slope=lambda t: 0.05 * np.sin(2 * np.pi * t / 90.0) + 0.0 * offsets,
        curvature=lambda t: np.where((t % 60.0) >= 30.0, np.sin(2 * np.pi * t / 12.0) / 28.0, 0.0) + 0.0 * offsets,
        **{"accel_noise_std": 0.02, "speed_noise_std": 0.003, "torque_noise_rel": 0.01, "seed": seed, **noise})
