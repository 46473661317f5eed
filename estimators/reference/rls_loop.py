"""Scalar per-truck loops of the mass regressions, the twins of :mod:`estimators.mass`."""

from __future__ import annotations

import math

import numpy as np

G = 9.80665


def regression_sample(frame, i: int, veh: dict) -> tuple[float, float]:
    """(y, φ) of truck i: y = T i_g i_0 η / r_e − ½ C_d A ρ v², φ = a_sen + f g."""
    v = frame.wheel_speed_mps[i]
    y = (frame.engine_torque_Nm[i] * frame.gear_ratio[i] * veh["final_drive"] * veh["driveline_efficiency"]
         / veh["wheel_radius_m"] - 0.5 * veh["drag_area_m2"] * veh["air_density_kgpm3"] * v * v)
    return y, frame.accel_long_mps2[i] + veh["rolling_resistance"] * G


def supervised(frame, i: int, phi: float, p: dict, force: float) -> bool:
    """The supervisory gate of one sample (``force``: the part of y explained by m φ, for the sign gate)."""
    return (frame.wheel_speed_mps[i] >= p["min_speed_mps"] and abs(phi) >= p["min_excitation_mps2"]
            and not (p["gate_brake"] and frame.brake[i]) and not (p["gate_shifting"] and frame.shifting[i])
            and not (p["require_sign_agreement"] and force * phi <= 0.0))


class ScalarMFFRLS:
    """θ, P of one truck; ``huber_c=None`` gives plain FFRLS.  θ is clipped to ``mass_bounds_kg``."""

    def __init__(self, params: dict, huber_c: float | None):
        self.p, self.c = params, huber_c
        self.theta = params["initial_mass_kg"]
        self.P = (params["initial_mass_std_kg"] / params["residual_std"]) ** 2

    def step(self, frame, i: int, veh: dict) -> bool:
        y, phi = regression_sample(frame, i, veh)
        if not (frame.active[i] and math.isfinite(y) and math.isfinite(phi) and supervised(frame, i, phi, self.p, y)):
            return False
        lam = self.p["forgetting"]
        r = y - phi * self.theta
        psi = 1.0 if self.c is None or abs(r) <= self.c else self.c / abs(r)
        gain = self.P * phi / (lam + phi * self.P * phi)
        lo, hi = self.p["mass_bounds_kg"]
        self.theta = min(max(self.theta + gain * psi * r, lo), hi)
        self.P = (1.0 - psi * gain * phi) * self.P / lam
        return True


class ScalarRLSMultipleForgetting:
    """One truck's Vahidi-style RLS (θ = [1/m, sin β]) in 2×2 matrix form, the twin of ``rls_mf``.

    Written from the equations, not from the batched code: u = [F_t − F_aero, −g],
    y = (v_k − v_{k−1})/Δt + f g, K = P u / (1 + uᵀ P u), θ += K (y − uᵀθ), θ₁ projected
    onto [1/m_max, 1/m_min] and θ₂ onto [−sin β_max, sin β_max], P = D (P − K uᵀ P) D with
    D = diag(λ₁^{-1/2}, λ₂^{-1/2}).
    """

    def __init__(self, params: dict):
        self.p = params
        m0, sigma = params["initial_mass_kg"], params["residual_std"]
        self.theta = np.array([1.0 / m0, 0.0])
        self.P = np.diag([(params["initial_mass_std_kg"] / m0**2 / sigma) ** 2,
                          (params["initial_grade_std"] / sigma) ** 2])
        self.D = np.diag([params["forgetting_mass"] ** -0.5, params["forgetting_grade"] ** -0.5])
        self.prev_speed = math.nan

    def step(self, frame, i: int, veh: dict) -> bool:
        v = frame.wheel_speed_mps[i]
        if not frame.active[i]:
            return False
        prev, self.prev_speed = self.prev_speed, v
        y = (v - prev) / frame.dt_s + veh["rolling_resistance"] * G
        force, _ = regression_sample(frame, i, veh)
        usable = math.isfinite(y) and math.isfinite(force)
        if not (usable and frame.wheel_speed_mps[i] >= self.p["min_speed_mps"]
                and not (self.p["gate_brake"] and frame.brake[i])
                and not (self.p["gate_shifting"] and frame.shifting[i])):
            return False
        u = np.array([force, -G])
        K = self.P @ u / (1.0 + u @ self.P @ u)
        self.theta = self.theta + K * (y - u @ self.theta)
        lo, hi = self.p["mass_bounds_kg"]
        self.theta[0] = min(max(self.theta[0], 1.0 / hi), 1.0 / lo)
        bound = math.sin(self.p["slope_bound_rad"])
        self.theta[1] = min(max(self.theta[1], -bound), bound)
        self.P = self.D @ (self.P - np.outer(K, u) @ self.P) @ self.D
        return True


class ScalarMFFRLSOffset:
    """One truck's joint mass-and-offset MFFRLS in 2×2 matrix form, the twin of ``mffrls_offset``.

    Written from the equations, not from the batched code: θ = [m, c], u = [φ, 1],
    r = y − uᵀθ, ψ = min(1, c_H/|r|), w = λψ / (λ + (1 − ψ) uᵀJ⁻¹u),
    J ← λJ + (1 − λ)J₀ + w u uᵀ, θ ← θ + J⁻¹[(1 − λ)J₀(θ₀ − θ) + w u r], then m projected onto
    the bounds with c moved along J's conditional; the output is m | c = 0 (and offset 0)
    until the accepted φ (weighted by ψ) have spread ≥ offset_min_spread_mps2 over ≥ offset_min_samples.
    """

    def __init__(self, params: dict):
        self.p = params
        m0, sigma = params["initial_mass_kg"], params["residual_std"]
        self.J0 = np.diag([(sigma / params["initial_mass_std_kg"]) ** 2,
                           (sigma / (m0 * params["initial_offset_std_mps2"])) ** 2])
        self.theta0 = np.array([m0, 0.0])
        self.theta = self.theta0.copy()
        self.J = self.J0.copy()
        self.sums = np.zeros(3)        # forgetting- and Huber-weighted count, Σφ, Σφ² of accepted samples
        self.free = False

    def step(self, frame, i: int, veh: dict) -> bool:
        y, phi = regression_sample(frame, i, veh)
        if not (frame.active[i] and math.isfinite(y) and math.isfinite(phi)
                and supervised(frame, i, phi, self.p, y - self.theta[1])):
            return False
        lam, huber = self.p["forgetting"], self.p["huber_c"]
        u = np.array([phi, 1.0])
        r = y - u @ self.theta
        psi = 1.0 if abs(r) <= huber else huber / abs(r)
        self.sums = lam * self.sums + psi * np.array([1.0, phi, phi * phi])
        count, total, squares = self.sums
        spread2 = squares / count - (total / count) ** 2
        self.free = self.free or (count >= self.p["offset_min_samples"]
                                  and spread2 >= self.p["offset_min_spread_mps2"] ** 2)
        w = lam * psi / (lam + (1.0 - psi) * (u @ np.linalg.solve(self.J, u)))
        self.J = lam * self.J + (1.0 - lam) * self.J0 + w * np.outer(u, u)
        theta = self.theta + np.linalg.solve(self.J, (1.0 - lam) * self.J0 @ (self.theta0 - self.theta) + w * u * r)
        lo, hi = self.p["mass_bounds_kg"]
        m = min(max(theta[0], lo), hi)
        self.theta = np.array([m, theta[1] - self.J[0, 1] / self.J[1, 1] * (m - theta[0])])
        return True

    def estimate(self) -> tuple[float, float, float]:
        """(mass, mass variance, offset) as the batched estimator reports them."""
        lo, hi = self.p["mass_bounds_kg"]
        var = self.p["residual_std"] ** 2
        if not self.free:
            m = self.theta[0] + self.J[0, 1] / self.J[0, 0] * self.theta[1]
            return min(max(m, lo), hi), var / self.J[0, 0], 0.0
        return self.theta[0], var * np.linalg.inv(self.J)[0, 0], -self.theta[1] / self.theta[0]
