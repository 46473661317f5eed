"""Per-truck reference of :class:`estimators.joint.JointEKF` on filterpy's ``ExtendedKalmanFilter``.

One object per truck; its law (:mod:`estimators.joint.law`) is written out
with Python floats and ``math``, and its covariance algebra is filterpy's:
``predict`` with F = I + Δt e₀ (∂α/∂x)ᵀ and Q, ``update`` once per scalar
measurement (z = [[v_w]], then z = [[a_sen]] relinearised at the state after
the first), which filterpy computes in the Joseph form
P = (I − KH) P (I − KH)ᵀ + K R Kᵀ where the batched filter uses P − K S Kᵀ.
filterpy's ``predict_x`` is linear, so it is overridden with the nonlinear
x + Δt α(x) e₀; filterpy does not gate, so the NIS ν²/S is computed here
from its P before each update.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

G = 9.80665
#: m_ref of θ = m_ref / m, kg (as :data:`estimators.joint.MASS_SCALE_KG`).
M_REF = 10_000.0
BLIND, KINEMATIC, SHIFT, DYNAMIC = range(4)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def step_law(frame, i: int, veh: dict) -> dict:
    """The law of truck ``i`` at this frame: mode, inputs and constants (floats)."""
    torque, gear, speed = float(frame.engine_torque_Nm[i]), float(frame.gear_ratio[i]), float(frame.wheel_speed_mps[i])
    yaw, steer = float(frame.yaw_rate_radps[i]), float(frame.steering_angle_rad[i])
    accel, brake, shifting = float(frame.accel_long_mps2[i]), bool(frame.brake[i]), bool(frame.shifting[i])
    force = torque * gear * veh["final_drive"] * veh["driveline_efficiency"] / veh["wheel_radius_m"]
    if not brake and not shifting and math.isfinite(force):
        mode = DYNAMIC
    elif shifting and not brake:
        mode = SHIFT
    else:
        mode = KINEMATIC if math.isfinite(accel) else BLIND
    r2 = veh["wheel_radius_m"] ** 2
    if shifting:
        m_rot = veh["wheel_inertia_kgm2"] / r2
    else:
        overall = gear * veh["final_drive"]
        m_rot = (veh["wheel_inertia_kgm2"] + (veh["engine_inertia_kgm2"] + veh["gearbox_inertia_kgm2"])
                 * overall * overall * veh["driveline_efficiency"]) / r2
    wheelbase, l_f, k_corner = veh["wheelbase_m"], veh["cog_to_front_axle_m"], veh["cornering_coefficient"]
    l_r = wheelbase - l_f
    lat = speed * yaw
    v_y = l_r * yaw - speed * lat / (k_corner * G)
    yaw_coupling = v_y * yaw
    cornering = lat * l_r / wheelbase * math.sin(steer)
    yaw_known, corner_known = math.isfinite(yaw_coupling), math.isfinite(cornering)
    pitch = veh["pitch_stiffness_rad_per_mps2"]
    return {"mode": mode, "force": force if mode == DYNAMIC else 0.0, "m_rot": m_rot if math.isfinite(m_rot) else 0.0,
            "k": 0.5 * veh["drag_area_m2"] * veh["air_density_kgpm3"], "f": veh["rolling_resistance"],
            "yaw": yaw_coupling if yaw_known else 0.0, "corner": cornering if corner_known else 0.0,
            "accel": accel, "kappa": G * pitch if math.isfinite(pitch) else 0.0,
            "assumed": (not yaw_known) or (not corner_known and mode >= SHIFT)}


def acceleration(x: np.ndarray, law: dict) -> tuple[float, np.ndarray]:
    """α(x) and ∂α/∂x (4,) of one truck's law."""
    v, beta, b, theta = (float(e) for e in x.ravel())
    mode, grad = law["mode"], np.zeros(4)
    if mode == KINEMATIC:
        scale = 1.0 / (1.0 + law["kappa"])
        grad[1], grad[2] = -scale * G * math.cos(beta), -scale
        return scale * (law["accel"] - b + law["yaw"] - G * math.sin(beta)), grad
    if mode == BLIND:
        return 0.0, grad
    inv_m = theta / M_REF
    rho = 1.0 / (1.0 + law["m_rot"] * inv_m)
    net = law["force"] - law["k"] * v * abs(v)
    alpha = rho * (inv_m * net + law["yaw"] - law["corner"] - G * (law["f"] * math.cos(beta) + math.sin(beta)))
    grad[0] = -2.0 * rho * inv_m * law["k"] * abs(v)
    grad[1] = -rho * G * (math.cos(beta) - law["f"] * math.sin(beta))
    grad[3] = rho * (net - law["m_rot"] * alpha) / M_REF
    return alpha, grad


def specific_force(x: np.ndarray, law: dict) -> tuple[float, np.ndarray]:
    """h_a(x) = (1 + κ)α − v_y r_z + g sin β + b and its gradient (4,)."""
    alpha, grad = acceleration(x, law)
    beta, b = float(x[1, 0]), float(x[2, 0])
    grad = (1.0 + law["kappa"]) * grad + np.array([0.0, G * math.cos(beta), 1.0, 0.0])
    return (1.0 + law["kappa"]) * alpha - law["yaw"] + G * math.sin(beta) + b, grad


class _JointFilter(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear predicted mean x + Δt α(x) e₀."""

    law: dict
    dt: float

    def predict_x(self, u=0):
        alpha, _ = acceleration(self.x, self.law)
        self.x = self.x + np.array([[self.dt * alpha], [0.0], [0.0], [0.0]])


class JointTwin:
    """One truck's joint EKF; ``params`` are the batched filter's hyperparameters, ``vehicle`` its constants."""

    def __init__(self, params: dict, vehicle: dict):
        self.p, self.veh = params, vehicle
        m0, sm = params["initial_mass_kg"], params["initial_mass_std_kg"]
        self.prior_std = np.array([math.sqrt(params["measurement_noise"][0]), params["initial_slope_std_rad"],
                                   params["initial_offset_std_mps2"], M_REF * sm / m0**2])
        self.kf = _JointFilter(dim_x=4, dim_z=1)
        self.kf.x = np.array([[math.nan], [0.0], [0.0], [M_REF / m0]])
        self.kf.P = np.diag(self.prior_std**2)

    def _anchor(self, speed: float) -> None:
        self.kf.x[0, 0] = speed
        self.kf.P[0, :] = 0.0
        self.kf.P[:, 0] = 0.0
        self.kf.P[0, 0] = self.p["measurement_noise"][0]

    def _update(self, z: float, h: float, H: np.ndarray, R: float, bound: float) -> bool:
        """A gated filterpy update of one scalar measurement; True if accepted."""
        Hrow = H.reshape(1, 4)
        S = (Hrow @ self.kf.P @ Hrow.T).item() + R
        if not (z - h) ** 2 <= bound * S:
            return False
        self.kf.update(np.array([[z]]), lambda _x: Hrow, lambda _x: np.array([[h]]), R=np.array([[R]]))
        return True

    def step(self, frame, i: int) -> dict:
        """One frame for truck ``i``: the outputs of :class:`~estimators.joint.JointEKF` as floats / bools."""
        speed = float(frame.wheel_speed_mps[i])
        flags = {"updated": False, "gated": False, "lateral_assumed": False}
        if not (bool(frame.active[i]) and math.isfinite(speed)):
            return self._outputs(flags)
        if math.isnan(self.kf.x[0, 0]):
            self._anchor(speed)
            return self._outputs(flags)
        law, dt = step_law(frame, i, self.veh), frame.dt_s
        _, grad = acceleration(self.kf.x, law)
        self.kf.law, self.kf.dt = law, dt
        self.kf.F = np.eye(4)
        self.kf.F[0] += dt * grad
        q = np.asarray(self.p["process_noise"], float) * dt
        q[0] += (dt * self.p["accel_input_std"]) ** 2 if law["mode"] == KINEMATIC else 0.0
        self.kf.Q = np.diag(q)
        self.kf.predict()
        r_v, r_a = self.p["measurement_noise"]
        if law["mode"] == BLIND:
            self._anchor(speed)
            return self._outputs(flags)
        flags["lateral_assumed"] = law["assumed"]
        speed_ok = self._update(speed, float(self.kf.x[0, 0]), np.array([1.0, 0.0, 0.0, 0.0]), r_v, self.p["gate"][0])
        if not speed_ok:
            self._anchor(speed)
        accel_ok = accel_rejected = False
        if law["mode"] >= SHIFT and math.isfinite(law["accel"]):
            h, H = specific_force(self.kf.x, law)
            accel_ok = self._update(law["accel"], h, H, r_a, self.p["gate"][1])
            accel_rejected = not accel_ok
        lo, hi = self.p["mass_bounds_kg"]
        self.kf.x[3, 0] = min(max(self.kf.x[3, 0], M_REF / hi), M_REF / lo)
        flags.update(updated=speed_ok or accel_ok, gated=(not speed_ok) or accel_rejected)
        return self._outputs(flags)

    def _outputs(self, flags: dict) -> dict:
        var = np.diag(self.kf.P).copy()
        limit = (self.p["support_ratio"] * self.prior_std) ** 2
        theta, beta, b = float(self.kf.x[3, 0]), float(self.kf.x[1, 0]), float(self.kf.x[2, 0])
        mass = M_REF / theta
        mass_ok, slope_ok = var[3] <= limit[3], var[1] <= limit[1]
        return {"mass_kg": mass if mass_ok else math.nan,
                "mass_var_kg2": var[3] * (mass / theta) ** 2 if mass_ok else math.nan,
                "slope_rad": beta if slope_ok else math.nan, "slope_var_rad2": var[1] if slope_ok else math.nan,
                "offset_mps2": b if var[2] <= limit[2] else math.nan,
                "offset_var_m2ps4": var[2] if var[2] <= limit[2] else math.nan,
                "mass_withheld": var[3] > limit[3], "slope_withheld": var[1] > limit[1],
                "offset_withheld": var[2] > limit[2], **flags}
