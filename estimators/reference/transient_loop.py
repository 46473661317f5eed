"""Scalar per-truck loop of :class:`estimators.mass.transient.ShiftMass`, for the equality tests.

It keeps each block's samples in a list and fits the block from them (not from running sums), so it checks
the batched filter's sums, regimes, chain breaks and event algebra by a second route.
"""

from __future__ import annotations

import math

from estimators.vehicle_dynamics import aero_drag, rotating_mass


class ScalarShiftMass:
    """One truck's ShiftMass: blocks of (τ, v, F') samples, a chain of the last two block summaries, A and B."""

    def __init__(self, params: dict):
        self.p = params
        self.info = 1.0 / params["initial_mass_std_kg"] ** 2
        self.moment = params["initial_mass_kg"] / params["initial_mass_std_kg"] ** 2
        self.events = 0
        self.shift_samples = 0
        self.block: list[tuple[float, float, float]] = []    # (t, v, F') of the block in progress
        self.block_key = None                               # (regime, gear, m_rot) of the block in progress
        self.chain: list[dict] = []                          # summaries of the last completed blocks, oldest first

    def _sample(self, frame, i: int, veh: dict):
        """(regime, gear, F', m_rot) of the sample; regime None stops the chain, "edge" only ends a block."""
        p, v = self.p, frame.wheel_speed_mps[i]
        if not (math.isfinite(v) and v >= p["min_speed_mps"]) or frame.brake[i]:
            return None, 0.0, 0.0, 0.0
        drag = aero_drag(0.5 * veh["drag_area_m2"] * veh["air_density_kgpm3"], v)
        if frame.shifting[i]:
            regime = "edge" if self.shift_samples * frame.dt_s < p["shift_edge_s"] - 1e-9 else "shift"
            wheels = veh["wheel_inertia_kgm2"] / veh["wheel_radius_m"] ** 2
            return regime, 0.0, -drag, 0.0 if math.isnan(wheels) else wheels
        gear = frame.gear_ratio[i]
        torque = frame.engine_torque_Nm[i]
        force = torque * gear * veh["final_drive"] * veh["driveline_efficiency"] / veh["wheel_radius_m"]
        if not math.isfinite(force):
            return None, 0.0, 0.0, 0.0
        wheel_rpm = v / veh["wheel_radius_m"] * gear * veh["final_drive"] * 60.0 / (2.0 * math.pi)
        if abs(frame.engine_speed_rpm[i] - wheel_rpm) > p["max_clutch_slip"] * wheel_rpm:
            return None, 0.0, 0.0, 0.0
        rot = float(rotating_mass(gear, veh["final_drive"], veh["driveline_efficiency"], veh["wheel_radius_m"],
                                  veh["engine_inertia_kgm2"], veh["gearbox_inertia_kgm2"], veh["wheel_inertia_kgm2"]))
        return "engaged", gear, force - drag, 0.0 if math.isnan(rot) else rot

    def step(self, frame, i: int, veh: dict) -> bool:
        """One frame for truck slot ``i``; True when an event counted."""
        if not frame.active[i]:
            return False
        regime, gear, force, rot = self._sample(frame, i, veh)
        counted = False
        if self.block and (regime in (None, "edge") or (regime, gear) != self.block_key[:2]):
            counted = self._close(frame.dt_s)
        if regime is None:
            self.chain = []
        self.shift_samples = self.shift_samples + 1 if frame.shifting[i] else 0
        if regime in ("engaged", "shift"):
            if not self.block:
                self.block_key = (regime, gear, rot)
            self.block.append((frame.t_s, frame.wheel_speed_mps[i], force))
            if len(self.block) * frame.dt_s >= self.p["block_s"] - 1e-9:
                counted = self._close(frame.dt_s) or counted
        return counted

    def _close(self, dt: float) -> bool:
        samples, rot = self.block, self.block_key[2]
        self.block = []
        if len(samples) < 3:
            return False
        t0, n = samples[0][0], len(samples)
        taus = [t - t0 for t, _, _ in samples]
        mean_tau = sum(taus) / n
        spread = sum((tau - mean_tau) ** 2 for tau in taus)
        accel = sum((tau - mean_tau) * v for tau, (_, v, _) in zip(taus, samples)) / spread
        span = n * dt
        weights = [tau * (span - tau) for tau in taus]
        force = sum(w * f for w, (_, _, f) in zip(weights, samples)) / sum(weights)
        block = {"accel": accel, "var": self.p["wheel_speed_std_mps"] ** 2 / spread, "y": force - rot * accel,
                 "force": force, "time": t0 + 0.5 * span, "rot": rot}
        counted = len(self.chain) == 2 and self._event(*self.chain, block)
        self.chain = [*self.chain, block][-2:]
        return counted

    def _event(self, first: dict, middle: dict, last: dict) -> bool:
        p = self.p
        mass = self.moment / self.info
        share = (middle["time"] - first["time"]) / (last["time"] - first["time"])
        terms = [(-(1.0 - share), first), (1.0, middle), (-share, last)]
        phi = sum(c * b["accel"] for c, b in terms)
        y = sum(c * b["y"] for c, b in terms)
        expected = sum(c * b["force"] / (mass + b["rot"]) for c, b in terms)
        s_phiphi = sum(c * c * b["var"] for c, b in terms)
        s_phiy = sum(c * c * b["rot"] * b["var"] for c, b in terms)
        var = sum(c * c * ((mass + b["rot"]) ** 2 * b["var"] + p["force_std_N"] ** 2) for c, b in terms)
        if abs(expected) < p["min_snr"] * math.sqrt(s_phiphi):
            return False
        z = (y - mass * phi) / math.sqrt(var)
        psi = min(1.0, p["huber_k"] / max(abs(z), 1e-300)) if self.supported() else 1.0
        self.info += psi / var * (phi * phi - s_phiphi)
        self.moment += psi / var * (phi * y + s_phiy)
        self.events += 1
        return True

    def supported(self) -> bool:
        mass = self.moment / self.info
        return (self.events >= self.p["min_events"] and self.info > 0
                and 1.0 / math.sqrt(self.info) <= self.p["max_relative_std"] * mass)

    @property
    def mass(self) -> float:
        lo, hi = self.p["mass_bounds_kg"]
        return min(max(self.moment / self.info, lo), hi) if self.supported() else math.nan
