"""Per-truck reference implementations built on filterpy 2.0, for the equality tests.

One object per truck, plain Python scalars and filterpy's matrix code; the
batched estimators must equal them step for step.  filterpy's traps and how
they are avoided here:

* ``CubatureKalmanFilter`` computes its update from the points of the
  *previous* posterior, not regenerated from the predicted covariance with Q
  added, so its update ignores Q.  It is not used: the CKF twin is
  filterpy's ``UnscentedKalmanFilter`` with ``MerweScaledSigmaPoints(2,
  alpha=1, beta=0, kappa=0)`` -- λ = 0, so the centre point has weight 0 and
  the other 2n points x ± √n·(Cholesky column) have weight 1/(2n): exactly the
  cubature rule -- and filterpy 2.0's UKF regenerates its sigma points after
  ``predict`` (the fix of its PR #192).
* ``IMMEstimator.predict(u)`` calls ``f.predict(u)``, which for a UKF is
  ``predict(dt=u)``: inputs would become the time step.  The twins' filters
  take their step inputs from :meth:`_ModelFilter.set_inputs` and ignore the
  argument of ``predict``; ``IMMEstimator.predict()`` is called without one.
* ``IMMEstimator.update(None)`` / ``UKF.update(None)`` keep the *stale*
  likelihoods of the previous step.  The twins never pass None: a rejected
  step (every model gated) sets μ = c̄ by hand and skips ``update``.
  ``IMMEstimator.update`` ends by recomputing ``cbar`` for the *next* step, so
  a step without mode evidence (dynamic model fell back) saves c̄ before it.
* ``ExtendedKalmanFilter`` keeps x as a column (2, 1); a 1-D z of shape (2,)
  minus a column broadcasts to a (2, 2) residual.  z is passed as a column and
  ``Hx`` returns a column.  Its ``predict`` is linear (F x + B u), so
  ``predict_x`` is overridden with the nonlinear f.
* filterpy's ``likelihood`` underflows to ``sys.float_info.min``; the tests
  keep innovations moderate so that both agree.

The divergence monitor of :mod:`estimators.slope.monitor` (re-initialise a filter
whose measurements were rejected for ``reset_after_s``) is mirrored here
with a fresh filterpy filter started at (v_w, α⁻¹(v_w, a_x)).
"""

from __future__ import annotations

import copy
import math

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, IMMEstimator, MerweScaledSigmaPoints, UnscentedKalmanFilter

from estimators.slope import MAX_SLOPE_RAD

G = 9.80665


class _Law:
    """Scalar α(v, β) = drive − k v|v| − g (f cos β + sin β), from per-truck scalars."""

    def __init__(self, drive: float, k: float, f: float):
        self.drive, self.k, self.f = drive, k, f

    def value(self, v: float, b: float) -> float:
        return self.drive - self.k * v * abs(v) - G * (self.f * math.cos(b) + math.sin(b))

    def partials(self, v: float, b: float) -> tuple[float, float]:
        return -2.0 * self.k * abs(v), G * (self.f * math.sin(b) - math.cos(b))

    def slope_for(self, v: float, accel: float, max_slope: float) -> float:
        """β in [−max_slope, max_slope] nearest to a root of α(v, β) = accel: f cos β + sin β = c."""
        c = (self.drive - self.k * v * abs(v) - accel) / G
        r = math.hypot(1.0, self.f)                      # f cos β + sin β = r sin(β + atan f)
        beta = math.asin(max(-1.0, min(1.0, c / r))) - math.atan(self.f)
        return max(-max_slope, min(max_slope, beta))


def kinematic_law(inputs: dict) -> _Law:
    """α = a_sen − g sin β."""
    return _Law(inputs["accel"], 0.0, 0.0)


def dynamic_law(inputs: dict, veh: dict, mass: float, gamma, x_prev, z, dt: float, R) -> _Law:
    """The dynamic model, with the §4.2 compensator solved as a 6×6 system (no closed form)."""
    v_w, r, delta = inputs["speed"], inputs["yaw"], inputs["steer"]
    l_r = veh["wheelbase_m"] - veh["cog_to_front_axle_m"]
    v_y = r * (l_r - v_w * v_w / (veh["cornering_coefficient"] * G))
    f_c = v_w * r * l_r / veh["wheelbase_m"] * math.sin(delta)
    f_t = inputs["torque"] * inputs["gear"] * veh["final_drive"] * veh["driveline_efficiency"] / veh["wheel_radius_m"]
    law = _Law(f_t / mass + v_y * r - f_c, 0.5 * veh["drag_area_m2"] * veh["air_density_kgpm3"] / mass,
               veh["rolling_resistance"])
    if gamma is None:
        return law
    c = np.array([math.cos(delta), math.cos(delta), -math.sin(delta), -math.sin(delta), 1.0, 1.0]) / mass
    v0, b0 = x_prev
    a_v, a_b = law.partials(v0, b0)
    jac_h = np.array([[1.0, 0.0], [a_v, a_b]])
    G_mat = np.vstack([c, np.zeros(6)])
    M_mat = np.vstack([np.zeros(6), c])
    C = M_mat + dt * jac_h @ G_mat
    z_hat = np.array([v0, law.value(v0, b0)])
    S = dt * jac_h @ np.array([law.value(v0, b0), 0.0])
    Rinv = np.linalg.inv(np.diag(R))
    d = np.linalg.solve(C.T @ Rinv @ C + np.diag(gamma), C.T @ Rinv @ (np.asarray(z) - z_hat - S))
    law.drive += float(c @ d)
    return law


def step_process_noise(params: dict, dt: float, name: str = "process_noise") -> np.ndarray:
    """Q of one step from ``params[name]``: per step, or per second times Δt (``process_noise_basis``)."""
    q = np.asarray(params[name] if params.get(name) is not None else params["process_noise"], float)
    return np.diag(q * dt if params.get("process_noise_basis", "step") == "second" else q)


class _ModelFilter:
    """Holds one model's per-step inputs and Q; used as a mixin with a filterpy filter."""

    def set_inputs(self, law: _Law, dt: float, Q: np.ndarray) -> None:
        self.law, self.step_dt, self.Q = law, dt, Q


class CKFTwin(_ModelFilter, UnscentedKalmanFilter):
    """filterpy UKF configured as a CKF, f(x) = [v + dt α, β], h(x) = [v, α]."""

    def __init__(self, x0, P0, Q, R):
        points = MerweScaledSigmaPoints(2, alpha=1.0, beta=0.0, kappa=0.0)
        super().__init__(dim_x=2, dim_z=2, dt=1.0, hx=self._h, fx=self._f, points=points)
        self.x, self.P, self.Q, self.R = np.array(x0, float), np.array(P0, float), np.diag(Q), np.diag(R)

    def _f(self, x, dt):
        return np.array([x[0] + self.step_dt * self.law.value(x[0], x[1]), x[1]])

    def _h(self, x):
        return np.array([x[0], self.law.value(x[0], x[1])])

    def predict(self, u=None):
        UnscentedKalmanFilter.predict(self)

    def nis(self, z) -> float:
        """NIS of z against the current prior, computed on a copy (state untouched)."""
        trial = copy.deepcopy(self)
        UnscentedKalmanFilter.update(trial, np.asarray(z))
        return float(trial.y @ trial.SI @ trial.y)


class EKFTwin(_ModelFilter, ExtendedKalmanFilter):
    """filterpy EKF with the nonlinear f in ``predict_x`` and analytic Jacobians."""

    def __init__(self, x0, P0, Q, R):
        super().__init__(dim_x=2, dim_z=2)
        self.x = np.array(x0, float).reshape(2, 1)
        self.P, self.Q, self.R = np.array(P0, float), np.diag(Q), np.diag(R)

    def predict_x(self, u=0):
        v, b = self.x[0, 0], self.x[1, 0]
        a_v, a_b = self.law.partials(v, b)
        self.F = np.array([[1.0 + self.step_dt * a_v, self.step_dt * a_b], [0.0, 1.0]])
        self.x = np.array([[v + self.step_dt * self.law.value(v, b)], [b]])

    def _H(self, x):
        a_v, a_b = self.law.partials(x[0, 0], x[1, 0])
        return np.array([[1.0, 0.0], [a_v, a_b]])

    def _hx(self, x):
        return np.array([[x[0, 0]], [self.law.value(x[0, 0], x[1, 0])]])

    def update_z(self, z) -> None:
        ExtendedKalmanFilter.update(self, np.asarray(z, float).reshape(2, 1), self._H, self._hx)

    def nis(self, z) -> float:
        trial = copy.deepcopy(self)
        trial.update_z(z)
        return float((trial.y.T @ trial.SI @ trial.y)[0, 0])


def _truck_inputs(frame, i: int) -> dict:
    return {"accel": frame.accel_long_mps2[i], "speed": frame.wheel_speed_mps[i], "yaw": frame.yaw_rate_radps[i],
            "steer": frame.steering_angle_rad[i], "torque": frame.engine_torque_Nm[i], "gear": frame.gear_ratio[i]}


def _usable(values) -> bool:
    return all(math.isfinite(x) for x in values)


class _RejectionClock:
    """Time over consecutive rejected steps; True from :meth:`tick` when it reaches ``reset_after_s``."""

    def __init__(self, reset_after_s: float):
        self.reset_after_s, self.seconds = reset_after_s, 0.0

    def tick(self, updated: bool, gated: bool, dt: float) -> bool:
        if updated:
            self.seconds = 0.0
        elif gated:
            self.seconds += dt
        if self.seconds >= self.reset_after_s - 1e-9:
            self.seconds = 0.0
            return True
        return False


def dynamic_defined(frame, i: int, inputs: dict, veh: dict, mass: float) -> bool:
    """The dynamic model holds: not braking, not shifting, a positive mass, every input it needs is finite."""
    needed = [mass, *(inputs[k] for k in ("speed", "yaw", "steer", "torque", "gear")),
              *(veh[k] for k in ("wheelbase_m", "cog_to_front_axle_m", "cornering_coefficient"))]
    return not frame.brake[i] and not frame.shifting[i] and _usable(needed) and mass > 0.0


def step_law(inputs: dict, veh: dict, mass: float, gamma, x_prev, z, dt: float, R, defined: bool) -> _Law:
    """The dynamic law where it is defined, else the kinematic one (the batched model's fallback)."""
    return dynamic_law(inputs, veh, mass, gamma, x_prev, z, dt, R) if defined else kinematic_law(inputs)


class SlopeTwin:
    """Per-truck twin of :class:`~estimators.slope.filters.SlopeFilter` (algebra "ckf" or "ekf").

    Parameters
    ----------
    method, model : str
        "ckf"/"ekf" and "kinematic"/"dynamic".
    params : dict
        The batched estimator's ``get_params()``.
    vehicle : dict
        This truck's vehicle constants (scalar per field).
    """

    def __init__(self, method: str, model: str, params: dict, vehicle: dict):
        self.method, self.model, self.params, self.vehicle = method, model, params, vehicle
        self.filter = None
        self.prev_speed = math.nan
        self.clock = _RejectionClock(params["reset_after_s"])

    def _law(self, frame, i, mass, x_prev, z):
        inputs = _truck_inputs(frame, i)
        if self.model == "kinematic":
            return kinematic_law(inputs), _usable([inputs["accel"]])
        defined = dynamic_defined(frame, i, inputs, self.vehicle, mass)
        return step_law(inputs, self.vehicle, mass, self.params.get("compensator_weight"), x_prev, z, frame.dt_s,
                        self.params["measurement_noise"], defined), defined or _usable([inputs["accel"]])

    def _initial(self, speed: float, slope: float = 0.0):
        p = self.params
        P0 = np.diag([p["initial_speed_var"], p["initial_slope_std_rad"] ** 2])
        cls = CKFTwin if self.method == "ckf" else EKFTwin
        return cls([speed, slope], P0, p["process_noise"], p["measurement_noise"])

    def step(self, frame, i: int, mass: float = math.nan) -> tuple[float, float, bool, bool, bool]:
        """(slope, slope variance, updated, gated, reset) of truck i after this frame."""
        speed = frame.wheel_speed_mps[i]
        z = (speed, (speed - self.prev_speed) / frame.dt_s)
        if frame.active[i]:
            self.prev_speed = speed
        updated = gated = reset = False
        if frame.active[i] and self.filter is None and math.isfinite(speed):
            self.filter = self._initial(speed)
        elif frame.active[i] and self.filter is not None and _usable(z):
            x = np.ravel(self.filter.x)
            law, ok = self._law(frame, i, mass, (x[0], x[1]), z)
            if ok:
                f = self.filter
                f.set_inputs(law, frame.dt_s, step_process_noise(self.params, frame.dt_s))
                f.predict()
                nis = f.nis(z)
                lo, hi = self.params["gate"]
                updated = lo <= nis <= hi
                gated = not updated
                if updated:
                    f.update_z(z) if self.method == "ekf" else UnscentedKalmanFilter.update(f, np.asarray(z))
                reset = self.clock.tick(updated, gated, frame.dt_s)
                if reset:
                    self.filter = self._initial(speed, law.slope_for(*z, MAX_SLOPE_RAD))
        if self.filter is None:
            return 0.0, self.params["initial_slope_std_rad"] ** 2, updated, gated, reset
        return float(np.ravel(self.filter.x)[1]), float(self.filter.P[1, 1]), updated, gated, reset


class IMMTwin:
    """Per-truck twin of :class:`~estimators.slope.imm.IMMCKF` on filterpy's ``IMMEstimator``."""

    def __init__(self, params: dict, vehicle: dict):
        self.params, self.vehicle = params, vehicle
        self.imm = None
        self.prev_speed = math.nan
        self.clock = _RejectionClock(params["reset_after_s"])

    def _initial(self, speed: float, slopes=(0.0, 0.0)) -> IMMEstimator:
        p = self.params
        P0 = np.diag([p["initial_speed_var"], p["initial_slope_std_rad"] ** 2])
        filters = [CKFTwin([speed, b], P0, p["process_noise"], p["measurement_noise"]) for b in slopes]
        return IMMEstimator(filters, np.array(p["initial_mode_probabilities"]), np.array(p["transition"]))

    def step(self, frame, i: int, mass: float) -> tuple[float, float, float, bool, bool, bool]:
        """(slope, slope variance, p_kinematic, updated, gated, reset) of truck i after this frame."""
        p = self.params
        speed = frame.wheel_speed_mps[i]
        z = (speed, (speed - self.prev_speed) / frame.dt_s)
        if frame.active[i]:
            self.prev_speed = speed
        updated = gated = reset = False
        inputs = _truck_inputs(frame, i)
        if frame.active[i] and self.imm is None and math.isfinite(speed):
            self.imm = self._initial(speed)
        elif frame.active[i] and self.imm is not None and _usable(z) and _usable([inputs["accel"]]):
            imm = self.imm
            # mixed initial conditions, as IMMEstimator.predict computes them, for the compensator
            mixed = [sum(w * f.x for f, w in zip(imm.filters, omega)) for omega in imm.omega.T]
            defined = dynamic_defined(frame, i, inputs, self.vehicle, mass)
            laws = [kinematic_law(inputs),
                    step_law(inputs, self.vehicle, mass, p.get("compensator_weight"), tuple(mixed[1]), z,
                             frame.dt_s, p["measurement_noise"], defined)]
            for f, law, name in zip(imm.filters, laws, ("process_noise", "dynamic_process_noise")):
                f.set_inputs(law, frame.dt_s, step_process_noise(p, frame.dt_s, name))
            imm.predict()
            lo, hi = p["gate"]
            updated = any(lo <= f.nis(z) <= hi for f in imm.filters)
            gated = not updated
            cbar = imm.cbar.copy()        # update() overwrites it with the next step's c̄
            if updated:
                imm.update(np.asarray(z))
            if not updated or not defined:   # no mode information: μ = c̄
                imm.mu = cbar
                imm._compute_mixing_probabilities()
                imm._compute_state_estimate()
            reset = self.clock.tick(updated, gated, frame.dt_s)
            if reset:
                self.imm = self._initial(speed, [law.slope_for(*z, MAX_SLOPE_RAD) for law in laws])
        if self.imm is None:
            return 0.0, p["initial_slope_std_rad"] ** 2, p["initial_mode_probabilities"][0], updated, gated, reset
        return float(self.imm.x[1]), float(self.imm.P[1, 1]), float(self.imm.mu[0]), updated, gated, reset
