"""Scalar per-truck loop of :class:`estimators.mass.excitation.ExcitedMFFRLS`, for the equality tests."""

from __future__ import annotations

import math

from estimators.reference.rls_loop import regression_sample


class ScalarExcitedMFFRLS:
    """One truck's MFFRLS on high-pass filtered (y, φ), restarted whenever the motion gate stops a sample."""

    def __init__(self, params: dict):
        self.p = params
        self.theta = params["initial_mass_kg"]
        self.P = (params["initial_mass_std_kg"] / params["residual_std"]) ** 2
        self.prev = None          # (y, φ) of the previous usable sample
        self.hp = (0.0, 0.0)      # (y^hp, φ^hp)

    def step(self, frame, i: int, veh: dict) -> bool:
        if not frame.active[i]:
            return False
        p = self.p
        y, phi = regression_sample(frame, i, veh)
        usable = (math.isfinite(y) and math.isfinite(phi) and frame.wheel_speed_mps[i] >= p["min_speed_mps"]
                  and not (p["gate_brake"] and frame.brake[i]) and not (p["gate_shifting"] and frame.shifting[i]))
        if not usable:
            self.prev = None
            return False
        a = p["highpass_time_constant_s"] / (p["highpass_time_constant_s"] + frame.dt_s)
        if self.prev is None:
            self.prev, self.hp = (y, phi), (0.0, 0.0)
            return False
        y_hp = a * (self.hp[0] + y - self.prev[0])
        phi_hp = a * (self.hp[1] + phi - self.prev[1])
        self.prev, self.hp = (y, phi), (y_hp, phi_hp)
        if abs(phi_hp) < p["min_excitation_mps2"] or (p["require_sign_agreement"] and y_hp * phi_hp <= 0.0):
            return False
        lam, c = p["forgetting"], p["huber_c"]
        r = y_hp - phi_hp * self.theta
        psi = 1.0 if abs(r) <= c else c / abs(r)
        gain = self.P * phi_hp / (lam + phi_hp * self.P * phi_hp)
        lo, hi = p["mass_bounds_kg"]
        self.theta = min(max(self.theta + gain * psi * r, lo), hi)
        self.P = (1.0 - psi * gain * phi_hp) * self.P / lam
        return True
