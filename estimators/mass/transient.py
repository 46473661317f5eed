r"""Mass from force transients (gear shifts, throttle steps) without an accelerometer, batched over slots.

The body-frame balance of :mod:`estimators.vehicle_dynamics` on a straight road, stepped as the plant
steps it (backward Euler: the forces of sample k act over the speed change v_{k−1} → v_k),

.. math::

    (m + m_{rot})\,\dot v = F_t - k v|v| - D(t), \qquad D = m g (f \cos\beta + \sin\beta),

has the slope only in D, which changes with the road, not with the driver.  Each slot's usable samples
are cut into *blocks* of at most ``block_s``; a block also ends where the regime changes (a shift starts
or ends, the gear changes).  A block of n samples at τ_j = j Δt gives the least-squares slope of the
wheel speed on time, â = Σ_j (τ_j − τ̄) v_j / S_ττ with variance σ_v² / S_ττ, which weighs the
sample accelerations (v_j − v_{j−1})/Δt by ω_j ∝ j (n − j); the force is weighted alike,

.. math::

    \tilde F = \frac{\sum_j \tau_j (T - \tau_j) F'_j}{\sum_j \tau_j (T - \tau_j)}, \quad T = n \Delta t,
    \quad F' = F_t - k v|v|, \qquad y = \tilde F - m_{rot} \hat a = m \hat a + \tilde D ,

with F_t = T i_g i_0 η / r_e while the clutch is closed, F_t = 0 while a shift interrupts traction, and
m_rot = m_rot(i_g) of :func:`~estimators.vehicle_dynamics.rotating_mass` (the engine side only while the
clutch is closed); D̃ is D at the block's centre t̄ = t_0 + T/2 up to its curvature.  Three consecutive
blocks P, S, Q of an unbroken chain (no brake, no slow, slipping or missing sample between them) form an
*event*: D is interpolated linearly between the centres of P and Q, λ = (t̄_S − t̄_P)/(t̄_Q − t̄_P), so
that with c = (−(1 − λ), 1, −λ)

.. math::

    \varphi = \textstyle\sum_w c_w \hat a_w, \qquad y = \textstyle\sum_w c_w y_w, \qquad y = m \varphi + e ,

the slope, the rolling resistance and any linear drift of them cancelled (the differencing of Fathy, Kang
& Stein 2008; shifts as the mass information of a truck: Bae, Ryu & Gerdes 2001, Lingman & Schmidtbauer
2002).  An event counts when the acceleration change the forces imply, |Σ c_w F̃_w / (m̂ + m_rot,w)|,
is at least ``min_snr`` standard deviations √s_φφ of its noise (chosen on the forces, not on the noisy φ).
Counted events are combined by bias-compensated weighted least squares: with the residual variance
:math:`v = \sum c_w^2 [(\hat m + m_{rot,w})^2 \sigma_{a,w}^2 + \sigma_F^2]`, a Huber weight
ψ = min(1, k/|z|) of z = (y − m̂ φ)/√v (once the estimate is reported) and w = ψ / v,

.. math::

    A = \frac{1}{\sigma_0^2} + \sum w (\varphi^2 - s_{\varphi\varphi}), \quad
    B = \frac{m_0}{\sigma_0^2} + \sum w (\varphi y + s_{\varphi y}), \quad
    \hat m = B / A, \quad \operatorname{var}\hat m = 1 / A,

where :math:`s_{\varphi\varphi} = \sum c_w^2 \sigma_{a,w}^2` and
:math:`s_{\varphi y} = \sum c_w^2 m_{rot,w} \sigma_{a,w}^2` remove the errors-in-variables bias of the
noisy accelerations (E[φ̂²] = φ² + s_φφ, E[φ̂ ŷ] = m φ² − s_φy).  Consecutive events share blocks, so
1/A understates the variance.  The estimate is reported (else NaN, and ``mass_withheld`` set) once
``min_events`` events counted and √(1/A) ≤ ``max_relative_std`` · m̂.

Assumptions: a straight road (no turning terms); the samples of a shift within ``shift_edge_s`` of its
start are left out (the torque ramps down and the clutch opens); the clutch is closed when the engine
speed is within ``max_clutch_slip`` of the speed the wheels and the gear impose (closed without an engine
speed); missing rotating inertias count as 0; the wheel speed's noise is white, ``wheel_speed_std_mps``;
``force_std_N`` is the error of a block's force.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from estimators.base import TORQUE_BALANCE_SIGNALS, Estimator, require
from estimators.features import FrameFeatures
from estimators.frame import Frame, VehicleParams
from estimators.kernels import step_alone
from estimators.mass.supervision import validated_mass_bounds
from estimators.vehicle_dynamics import rotating_mass

#: Regime of a sample or block: none (breaks the chain), traction with the clutch closed, a shift, a shift's
#: opening edge (ends a block, is not used, keeps the chain).
NO_BLOCK, ENGAGED, SHIFT, SHIFT_EDGE = 0, 1, 2, 3
#: Fewest samples of a block that gives an acceleration.
MIN_BLOCK_SAMPLES = 3
#: Running sums of the block in progress: n, Στ, Στ², Σv, Στv, ΣτF, Στ²F (τ = t − t_start).
_SUMS = ("n", "s_t", "s_tt", "s_v", "s_tv", "s_tf", "s_ttf")
#: Summary of a completed block: â, σ_a², y, F̃, t̄, m_rot, valid.
_SUMMARY = ("accel", "accel_var", "force_y", "force", "time", "rot_mass", "valid")


def drivetrain_terms(frame: Frame, vehicle: VehicleParams) -> dict[str, np.ndarray]:
    """The state-free drivetrain terms of each slot's sample (or each row's, for a frame of rows).

    Returns
    -------
    dict of str to ndarray
        ``wheel_rpm``: the engine speed the wheels and the gear impose, v / r_e · i_g i_0 · 60 / 2π, rpm;
        ``coupled``, ``wheels``: m_rot(i_g) with the clutch closed and J_w / r_e² with it open, kg;
        ``drag``: k v|v|, N.
    """
    v = frame.wheel_speed_mps
    with np.errstate(invalid="ignore"):
        return {"wheel_rpm": v / vehicle.wheel_radius_m * frame.gear_ratio * vehicle.final_drive * 60.0 / (2.0 * np.pi),
                "coupled": rotating_mass(frame.gear_ratio, vehicle.final_drive, vehicle.driveline_efficiency,
                                         vehicle.wheel_radius_m, vehicle.engine_inertia_kgm2,
                                         vehicle.gearbox_inertia_kgm2, vehicle.wheel_inertia_kgm2),
                "wheels": vehicle.wheel_inertia_kgm2 / (vehicle.wheel_radius_m * vehicle.wheel_radius_m),
                "drag": vehicle.drag_force(v)}


class ShiftMass(Estimator):
    """Mass from the force transients of shifts and throttle steps, no accelerometer (module docstring).

    Parameters
    ----------
    block_s : float
        Longest block, s (> 0; a shift of the bench's trucks takes 1 s).
    shift_edge_s : float
        The samples of a shift within this time of its start are not used, s (>= 0).
    min_snr : float
        Smallest ratio of the implied acceleration change to its noise of an event that counts (>= 0).
    wheel_speed_std_mps : float
        White noise σ_v of the wheel speed, m/s (> 0).
    force_std_N : float
        Error σ_F of a block's mean force (torque noise, unmodelled forces), N (>= 0).
    huber_k : float
        Huber threshold on the standardised event residual (> 0).
    min_events, max_relative_std : int, float
        Report the mass after this many events, once √var / m̂ is at most this.
    max_clutch_slip : float
        Largest relative difference of engine and gear-imposed speed with the clutch closed (> 0).
    min_speed_mps : float
        No sample below this wheel speed, m/s.
    initial_mass_kg, initial_mass_std_kg : float
        Prior mean m_0 and standard deviation σ_0, kg.
    mass_bounds_kg : (float, float)
        Range the reported estimate is clipped to, kg.

    Attributes
    ----------
    info_, moment_ : ndarray (N,)
        A (1/kg²) and B (1/kg) of the module docstring.
    events_ : ndarray (N,)
        Events counted.
    shift_samples_ : ndarray (N,)
        Samples since the shift in progress started (0: none).
    regime_, gear_ : ndarray (N,)
        Regime and gear ratio of the block in progress.
    n_, s_t_, s_tt_, s_v_, s_tv_, s_tf_, s_ttf_, start_s_, block_rot_mass_ : ndarray (N,)
        Its running sums (:data:`_SUMS`), start time (s) and m_rot (kg).
    prev_*_, last_*_ : ndarray (N,)
        Summaries of the two last completed blocks of the chain (P and S).
    """

    quantity = "mass"
    outputs = ("mass_kg", "mass_var_kg2", "updated", "gated", "mass_withheld")
    requires: ClassVar[Mapping[str, tuple[str, ...]]] = {"mass": TORQUE_BALANCE_SIGNALS}

    def __init__(self, block_s: float = 1.5, shift_edge_s: float = 0.1, min_snr: float = 1.0,
                 wheel_speed_std_mps: float = 0.0205, force_std_N: float = 200.0, huber_k: float = 2.0,
                 min_events: int = 3,
                 max_relative_std: float = 0.1, max_clutch_slip: float = 0.05, min_speed_mps: float = 2.0,
                 initial_mass_kg: float = 20000.0, initial_mass_std_kg: float = 10000.0,
                 mass_bounds_kg=(2000.0, 80000.0)):
        owner = type(self).__name__
        require(block_s > 0, owner, "block_s", block_s, "a block length > 0 s")
        require(shift_edge_s >= 0, owner, "shift_edge_s", shift_edge_s, "a time >= 0 s")
        require(min_snr >= 0, owner, "min_snr", min_snr, "a ratio >= 0")
        require(wheel_speed_std_mps > 0, owner, "wheel_speed_std_mps", wheel_speed_std_mps, "a noise > 0 m/s")
        require(force_std_N >= 0, owner, "force_std_N", force_std_N, "a force error >= 0 N")
        require(huber_k > 0, owner, "huber_k", huber_k, "a positive threshold")
        require(min_events >= 1 and float(min_events).is_integer(), owner, "min_events", min_events,
                "a whole number >= 1")
        require(max_relative_std > 0, owner, "max_relative_std", max_relative_std, "a positive fraction")
        require(max_clutch_slip > 0, owner, "max_clutch_slip", max_clutch_slip, "a positive fraction")
        require(min_speed_mps >= 0, owner, "min_speed_mps", min_speed_mps, "a non-negative speed")
        require(initial_mass_kg > 0, owner, "initial_mass_kg", initial_mass_kg, "a positive mass")
        require(initial_mass_std_kg > 0, owner, "initial_mass_std_kg", initial_mass_std_kg, "a positive number")
        self.mass_bounds_kg = validated_mass_bounds(owner, mass_bounds_kg, initial_mass_kg)
        self.block_s = block_s
        self.shift_edge_s = shift_edge_s
        self.min_snr = min_snr
        self.wheel_speed_std_mps = wheel_speed_std_mps
        self.force_std_N = force_std_N
        self.huber_k = huber_k
        self.min_events = min_events
        self.max_relative_std = max_relative_std
        self.max_clutch_slip = max_clutch_slip
        self.min_speed_mps = min_speed_mps
        self.initial_mass_kg = initial_mass_kg
        self.initial_mass_std_kg = initial_mass_std_kg

    def _allocate(self, n_slots: int) -> None:
        for name in ("info_", "moment_", "events_", "shift_samples_", "regime_", "gear_", "start_s_", "block_rot_mass_",
                     *(f"{s}_" for s in _SUMS)):
            setattr(self, name, np.zeros(n_slots))
        for name in _SUMMARY:
            for role in ("prev", "last"):
                setattr(self, f"{role}_{name}_", np.zeros(n_slots, dtype=bool if name == "valid" else float))

    def reset(self, slots: np.ndarray) -> None:
        self.info_[slots] = 1.0 / self.initial_mass_std_kg**2
        self.moment_[slots] = self.initial_mass_kg / self.initial_mass_std_kg**2
        self.events_[slots] = 0.0
        self.shift_samples_[slots] = 0.0
        self._clear_block(slots)
        self.prev_valid_[slots] = False
        self.last_valid_[slots] = False

    def _clear_block(self, slots: np.ndarray) -> None:
        """No block in progress at ``slots`` (index or mask)."""
        self.regime_[slots] = NO_BLOCK
        for name in _SUMS:
            getattr(self, f"{name}_")[slots] = 0.0

    def _samples(self, frame: Frame, features: FrameFeatures) -> dict[str, np.ndarray]:
        """Per slot: the sample's regime (NO_BLOCK: stops the chain), gear, force F_t − k v|v| and m_rot."""
        v, terms = frame.wheel_speed_mps, drivetrain_terms(frame, self.vehicle_)
        with np.errstate(invalid="ignore"):
            slip = np.abs(frame.engine_speed_rpm - terms["wheel_rpm"]) > self.max_clutch_slip * terms["wheel_rpm"]
            moving = frame.active & np.isfinite(v) & (v >= self.min_speed_mps) & ~frame.brake
            engaged = moving & ~frame.shifting & np.isfinite(features.traction_force_N) & ~slip
            shift = moving & frame.shifting
        edge = shift & (self.shift_samples_ * frame.dt_s < self.shift_edge_s - 1e-9)
        regime = np.where(engaged, ENGAGED, np.where(edge, SHIFT_EDGE, np.where(shift, SHIFT, NO_BLOCK)))
        present = frame.active & np.isfinite(v) & (frame.shifting | np.isfinite(features.traction_force_N))
        return {"regime": regime, "gear": np.where(engaged, frame.gear_ratio, 0.0),
                "force": np.where(engaged, features.traction_force_N, 0.0) - terms["drag"],
                "rot_mass": np.nan_to_num(np.where(engaged, terms["coupled"], terms["wheels"]), nan=0.0),
                "gated": present & (regime == NO_BLOCK)}

    def step(self, frame: Frame, mass_kg: np.ndarray | None = None,
             features: FrameFeatures | None = None) -> dict[str, np.ndarray]:
        compiled = step_alone(self, frame, mass_kg, features)
        return compiled if compiled is not None else self._reference_step(frame, features)

    def _reference_step(self, frame: Frame, features: FrameFeatures | None) -> dict[str, np.ndarray]:
        """The numpy step (module docstring), the reference of the compiled one."""
        if features is None:
            features = FrameFeatures(frame, self.vehicle_)
        sample = self._samples(frame, features)
        regime, active = sample["regime"], frame.active
        in_block = active & (self.regime_ != NO_BLOCK)
        ends = in_block & ((regime != self.regime_) | (sample["gear"] != self.gear_))
        updated = self._close_blocks(ends, frame.dt_s)
        breaks = active & (regime == NO_BLOCK)
        self.prev_valid_[breaks] = False
        self.last_valid_[breaks] = False
        np.copyto(self.shift_samples_, np.where(frame.shifting, self.shift_samples_ + 1.0, 0.0), where=active)
        self._add_sample(frame, sample, active & ((regime == ENGAGED) | (regime == SHIFT)))
        full = active & (self.regime_ != NO_BLOCK) & (self.n_ * frame.dt_s >= self.block_s - 1e-9)
        updated |= self._close_blocks(full, frame.dt_s)
        mass, var, withheld = self.estimate()
        return {"mass_kg": mass, "mass_var_kg2": var, "updated": updated, "gated": sample["gated"],
                "mass_withheld": withheld}

    def _add_sample(self, frame: Frame, sample: dict[str, np.ndarray], usable: np.ndarray) -> None:
        """Add the usable slots' sample to their block in progress (starting one where there is none)."""
        start = usable & (self.regime_ == NO_BLOCK)
        self.start_s_[start] = frame.t_s
        self.regime_[start] = sample["regime"][start]
        self.gear_[start] = sample["gear"][start]
        self.block_rot_mass_[start] = sample["rot_mass"][start]
        tau, v = frame.t_s - self.start_s_, frame.wheel_speed_mps
        force = sample["force"]
        for name, term in (("n", 1.0), ("s_t", tau), ("s_tt", tau * tau), ("s_v", v), ("s_tv", tau * v),
                           ("s_tf", tau * force), ("s_ttf", tau * tau * force)):
            total = getattr(self, f"{name}_")
            np.copyto(total, total + term, where=usable)

    def _close_blocks(self, slots: np.ndarray, dt: float) -> np.ndarray:
        """End the blocks in progress at ``slots``; a long enough block joins the chain. Returns: events counted."""
        n = self.n_
        long_enough = slots & (n >= MIN_BLOCK_SAMPLES)
        span = n * dt
        with np.errstate(invalid="ignore", divide="ignore"):
            spread = self.s_tt_ - self.s_t_ * self.s_t_ / n
            accel = (self.s_tv_ - self.s_t_ * self.s_v_ / n) / spread
            force = (span * self.s_tf_ - self.s_ttf_) / (span * self.s_t_ - self.s_tt_)
            block = {"accel": accel, "accel_var": self.wheel_speed_std_mps**2 / spread,
                     "force_y": force - self.block_rot_mass_ * accel, "force": force,
                     "time": self.start_s_ + 0.5 * span, "rot_mass": self.block_rot_mass_.copy(),
                     "valid": np.ones(n.shape, dtype=bool)}
        counted = self._count_events(long_enough, block)
        for name in _SUMMARY:
            prev, last = getattr(self, f"prev_{name}_"), getattr(self, f"last_{name}_")
            np.copyto(prev, last, where=long_enough)
            np.copyto(last, block[name], where=long_enough)
        self._clear_block(slots)
        return counted

    def _count_events(self, slots: np.ndarray, block: dict[str, np.ndarray]) -> np.ndarray:
        """Form the events (P, S, Q = ``block``) at ``slots`` and add those that count to A and B."""
        ready = slots & self.prev_valid_ & self.last_valid_
        with np.errstate(invalid="ignore", divide="ignore"):
            share = (self.last_time_ - self.prev_time_) / (block["time"] - self.prev_time_)
            weights = ((-(1.0 - share), self.prev_accel_, self.prev_accel_var_, self.prev_force_y_, self.prev_force_,
                        self.prev_rot_mass_),
                       (1.0, self.last_accel_, self.last_accel_var_, self.last_force_y_, self.last_force_,
                        self.last_rot_mass_),
                       (-share, block["accel"], block["accel_var"], block["force_y"], block["force"],
                        block["rot_mass"]))
            mass = self.moment_ / self.info_
            phi = y = expected_phi = s_phiphi = s_phiy = var = 0.0
            for c, accel, accel_var, force_y, block_force, rot_mass in weights:
                phi = phi + c * accel
                y = y + c * force_y
                expected_phi = expected_phi + c * block_force / (mass + rot_mass)
                s_phiphi = s_phiphi + c * c * accel_var
                s_phiy = s_phiy + c * c * rot_mass * accel_var
                var = var + c * c * ((mass + rot_mass) ** 2 * accel_var + self.force_std_N**2)
            z = (y - mass * phi) / np.sqrt(var)
            psi = np.where(self._supported(mass), np.minimum(1.0, self.huber_k / np.maximum(np.abs(z), 1e-300)), 1.0)
            weight = psi / var
            counts = (ready & (np.abs(expected_phi) >= self.min_snr * np.sqrt(s_phiphi))
                      & np.isfinite(weight * phi * y))
        np.copyto(self.info_, self.info_ + weight * (phi * phi - s_phiphi), where=counts)
        np.copyto(self.moment_, self.moment_ + weight * (phi * y + s_phiy), where=counts)
        self.events_[counts] += 1.0
        return counts

    def _withheld(self, mass: np.ndarray) -> np.ndarray:
        """Slots whose events do not support an estimate: too few of them, A ≤ 0 or √(1/A) > max_relative_std · m̂
        (a NaN m̂, which no event should produce, is not flagged)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return ((self.events_ < self.min_events) | ~(self.info_ > 0)
                    | (1.0 / np.sqrt(self.info_) > self.max_relative_std * mass))

    def _supported(self, mass: np.ndarray) -> np.ndarray:
        """Slots whose events support an estimate: not :meth:`_withheld` and m̂ not NaN."""
        return ~self._withheld(mass) & ~np.isnan(mass)

    def estimate(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """m̂ = B/A clipped to ``mass_bounds_kg`` and 1/A, kg and kg², NaN where not supported; the withheld flags."""
        with np.errstate(invalid="ignore", divide="ignore"):
            mass = self.moment_ / self.info_
            withheld = self._withheld(mass)
            supported = ~withheld & ~np.isnan(mass)
            return (np.where(supported, np.clip(mass, *self.mass_bounds_kg), np.nan),
                    np.where(supported, 1.0 / self.info_, np.nan), withheld)
