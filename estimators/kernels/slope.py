"""Kernels of the slope filters: :class:`~estimators.slope.filters.SlopeFilter` and :class:`~estimators.slope.IMMCKF`.

Packed state of a single filter, rows of ``state[j, :, s]``: v, β, P00, P01,
P11, previous wheel speed, rejection clock.  Of the IMM: the (5, 2) model
states row-major (v₀, v₁, β₀, β₁, …, P11₀, P11₁), μ₀, μ₁, previous wheel
speed, rejection clock.  A row runs the reference step of its slot
(``SlopeFilter.step`` / ``IMMCKF.step``): measurement z = (v_w, a_x) with
a_x = (v_w − v_prev)/Δt, the model's law (the dynamic one with its
compensator, kinematic where undefined), predict, update, χ² gate, the
divergence monitor and its re-initialisation.
"""

from __future__ import annotations

import math

from estimators.base import GRAVITY
from estimators.kernels import njit
from estimators.kernels.gaussian import (ckf_predict, ckf_update, compensator, dynamic_law, ekf_predict, ekf_update,
                                         law_slope_for)
from estimators.slope.monitor import MAX_SLOPE_RAD

#: Columns of a single filter's parameter row (filled by :mod:`estimators.kernels.families`).
FILTER_PARAMS = ("linearised", "dynamic", "compensated", "spread_w0", "spread_w1", "q_v", "q_b", "per_second",
                 "r_v", "r_a", "gate_lower", "gate_upper", "reset_threshold_s", "speed_var", "slope_var")
#: Columns of the IMM's parameter row.
IMM_PARAMS = ("compensated", "spread_w0", "spread_w1", "q_v0", "q_b0", "q_v1", "q_b1", "per_second", "r_v", "r_a",
              "gate_lower", "gate_upper", "reset_threshold_s", "speed_var", "slope_var", "p00", "p01", "p10", "p11",
              "mu0", "mu1")


@njit
def measurement(speed, previous, dt, active):
    """(z_speed, z_accel, present): the wheel speed, its backward difference and whether both are usable."""
    z_accel = (speed - previous) / dt
    return speed, z_accel, active and math.isfinite(speed) and math.isfinite(z_accel)


@njit
def rejection_clock(clock, valid, accept, dt, threshold):
    """The monitor's clock after this step and whether it fired (``DivergenceMonitor.diverged``)."""
    if accept:
        clock = 0.0
    elif valid:
        clock += dt
    if clock >= threshold:
        return 0.0, True
    return clock, False


@njit
def filter_law(p, mass, traction, yaw_coupling, cornering, aero, rolling, sin_steer, known, accel, v_prev, beta_prev,
               z_speed, z_accel, dt):
    """The step's law (drive, drag, amplitude, phase, general) of one filter and whether its inputs are usable."""
    if p[1] == 0.0:
        return accel, 0.0, GRAVITY, 0.0, False, math.isfinite(accel)
    drive, drag, amplitude, phase, defined = dynamic_law(mass, traction, yaw_coupling, cornering, aero, rolling,
                                                         known, accel)
    if p[2] != 0.0 and defined:
        drive = drive + compensator(drive, drag, amplitude, phase, p[3], p[4], sin_steer, mass, v_prev, beta_prev,
                                    z_speed, z_accel, dt, p[8], p[9])
    return drive, drag, amplitude, phase, True, defined or math.isfinite(accel)


@njit
def filter_rows(state, params, mass, slots, dt, active, speed, accel, traction, yaw_coupling, cornering, aero,
                rolling, sin_steer, known, out_slope, out_var, out_updated, out_gated, out_reset):
    """Step rows of the single slope filters of ``params`` (V, len(FILTER_PARAMS)), state (V, 7, S)."""
    one_slot = state.shape[2] == 1  # the reference's moments are a matrix-vector product (kernels.gaussian)
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            x = state[j, :, s]
            h = dt[r]
            z_speed, z_accel, present = measurement(speed[r], x[5], h, active[r])
            if active[r] and math.isnan(x[0]) and math.isfinite(z_speed):
                x[0] = z_speed
            if active[r]:
                x[5] = z_speed
            drive, drag, amp, phase, general, usable = filter_law(
                p, mass[j, r], traction[r], yaw_coupling[r], cornering[r], aero[r], rolling[r], sin_steer[r],
                known[r], accel[r], x[0], x[1], z_speed, z_accel, h)
            valid = present and usable
            accept = False
            if valid:
                q_v, q_b = (p[5] * h, p[6] * h) if p[7] != 0.0 else (p[5], p[6])
                if p[0] == 0.0:
                    prior = ckf_predict(x[0], x[1], x[2], x[3], x[4], drive, drag, amp, phase, general, h, q_v, q_b,
                                        one_slot)
                    post = ckf_update(prior[0], prior[1], prior[2], prior[3], prior[4], drive, drag, amp, phase,
                                      general, z_speed, z_accel, p[8], p[9], one_slot)
                else:
                    prior = ekf_predict(x[0], x[1], x[2], x[3], x[4], drive, drag, amp, phase, general, h, q_v, q_b)
                    post = ekf_update(prior[0], prior[1], prior[2], prior[3], prior[4], drive, drag, amp, phase,
                                      general, z_speed, z_accel, p[8], p[9])
                accept = post[5] >= p[10] and post[5] <= p[11]
                if accept:
                    store_model(x, 0, 1, post)
                else:
                    store_model(x, 0, 1, prior)
            x[6], diverged = rejection_clock(x[6], valid, accept, h, p[12])
            if diverged:
                x[0] = z_speed
                x[1] = law_slope_for(z_speed, z_accel, drive, drag, amp, phase, MAX_SLOPE_RAD)
                x[2], x[3], x[4] = p[13], 0.0, p[14]
            out_slope[j, r] = x[1]
            out_var[j, r] = x[4]
            out_updated[j, r] = accept
            out_gated[j, r] = valid and not accept
            out_reset[j, r] = diverged


@njit
def store_model(x, offset, stride, values):
    """Write the five state rows of ``values`` into x[offset], x[offset + stride], …, x[offset + 4 stride]."""
    for k in range(5):
        x[offset + k * stride] = values[k]


@njit
def imm_mix(x, p):
    """Predicted mode probabilities c̄ and the mixed initial conditions (``IMMCKF._mix``) of one slot.

    Returns (c̄₀, c̄₁, mixed) with the mixed (5, 2) states flat in the packed order (v₀, v₁, β₀, β₁, …).
    """
    from0, from1 = p[15] * x[10], p[16] * x[10]
    cbar0, cbar1 = from0 + p[17] * x[11], from1 + p[18] * x[11]
    w0, w1 = from0 / cbar0, from1 / cbar1
    spread0, spread1 = w0 * (1.0 - w0), w1 * (1.0 - w1)
    dv, db = x[0] - x[1], x[2] - x[3]
    dP00, dP01, dP11 = x[4] - x[5], x[6] - x[7], x[8] - x[9]
    mixed = (x[1] + w0 * dv, x[1] + w1 * dv, x[3] + w0 * db, x[3] + w1 * db,
             (x[5] + w0 * dP00) + spread0 * (dv * dv), (x[5] + w1 * dP00) + spread1 * (dv * dv),
             (x[7] + w0 * dP01) + spread0 * (dv * db), (x[7] + w1 * dP01) + spread1 * (dv * db),
             (x[9] + w0 * dP11) + spread0 * (db * db), (x[9] + w1 * dP11) + spread1 * (db * db))
    return cbar0, cbar1, mixed


@njit
def imm_model(mixed, i, drive, drag, amp, phase, h, q_v, q_b, z_speed, z_accel, r_v, r_a):
    """Predict and update model ``i`` from its mixed state: (prior, posterior-with-NIS-and-log-likelihood)."""
    prior = ckf_predict(mixed[i], mixed[2 + i], mixed[4 + i], mixed[6 + i], mixed[8 + i], drive, drag, amp, phase,
                        True, h, q_v, q_b, False)  # both models' points in one product: summed in order
    post = ckf_update(prior[0], prior[1], prior[2], prior[3], prior[4], drive, drag, amp, phase, True, z_speed,
                      z_accel, r_v, r_a, False)
    return prior, post


@njit
def kinematic_probability(cbar0, cbar1, loglik0, loglik1, fallback):
    """μ_kin = c̄₀Λ₀ / (c̄₀Λ₀ + c̄₁Λ₁) in the log domain, Λ₁ := Λ₀ where the dynamic law fell back."""
    evidence = 0.0 if fallback else loglik1 - loglik0
    log_ratio = (math.log(cbar1) - math.log(cbar0)) + evidence
    if log_ratio < -700.0:
        log_ratio = -700.0
    elif log_ratio > 700.0:
        log_ratio = 700.0
    return 1.0 / (1.0 + math.exp(log_ratio))


@njit
def imm_rows(state, params, mass, slots, dt, active, speed, accel, traction, yaw_coupling, cornering, aero,
             rolling, sin_steer, known, out_slope, out_var, out_p_kin, out_p_dyn, out_updated, out_gated, out_reset):
    """Step rows of the IMM-CKFs of ``params`` (V, len(IMM_PARAMS)), state (V, 14, S)."""
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            x = state[j, :, s]
            h = dt[r]
            z_speed, z_accel, present = measurement(speed[r], x[12], h, active[r])
            if active[r] and math.isnan(x[0]) and math.isfinite(z_speed):
                x[0] = z_speed
            if active[r]:
                x[12] = z_speed
            if math.isnan(x[1]):
                x[1] = x[0]
            cbar0, cbar1, mixed = imm_mix(x, p)
            m = mass[j, r]
            drive, drag, amp, phase, defined = dynamic_law(m, traction[r], yaw_coupling[r], cornering[r], aero[r],
                                                           rolling[r], known[r], accel[r])
            if p[0] != 0.0 and defined:
                drive = drive + compensator(drive, drag, amp, phase, p[1], p[2], sin_steer[r], m, mixed[1],
                                            mixed[3], z_speed, z_accel, h, p[8], p[9])
            valid = present and math.isfinite(accel[r])  # the kinematic model needs a_sen; the dynamic falls back to it
            accept = False
            if valid:
                per_second = p[7] != 0.0
                prior0, post0 = imm_model(mixed, 0, accel[r], 0.0, GRAVITY, 0.0, h, p[3] * h if per_second else p[3],
                                          p[4] * h if per_second else p[4], z_speed, z_accel, p[8], p[9])
                prior1, post1 = imm_model(mixed, 1, drive, drag, amp, phase, h, p[5] * h if per_second else p[5],
                                          p[6] * h if per_second else p[6], z_speed, z_accel, p[8], p[9])
                accept = (p[10] <= post0[5] <= p[11]) or (p[10] <= post1[5] <= p[11])
                if accept:
                    store_model(x, 0, 2, post0)
                    store_model(x, 1, 2, post1)
                else:
                    store_model(x, 0, 2, prior0)
                    store_model(x, 1, 2, prior1)
                mu_kin = kinematic_probability(cbar0, cbar1, post0[6], post1[6], not defined) if accept else cbar0
                x[10], x[11] = mu_kin, 1.0 - mu_kin
            x[13], diverged = rejection_clock(x[13], valid, accept, h, p[12])
            if diverged:
                x[0] = x[1] = z_speed
                x[2] = law_slope_for(z_speed, z_accel, accel[r], 0.0, GRAVITY, 0.0, MAX_SLOPE_RAD)
                x[3] = law_slope_for(z_speed, z_accel, drive, drag, amp, phase, MAX_SLOPE_RAD)
                x[4] = x[5] = p[13]
                x[6] = x[7] = 0.0
                x[8] = x[9] = p[14]
                x[10], x[11] = p[19], p[20]
            spread = x[2] - x[3]
            out_slope[j, r] = x[10] * x[2] + x[11] * x[3]
            out_var[j, r] = (x[10] * x[8] + x[11] * x[9]) + x[10] * x[11] * (spread * spread)
            out_p_kin[j, r] = x[10]
            out_p_dyn[j, r] = x[11]
            out_updated[j, r] = accept
            out_gated[j, r] = valid and not accept
            out_reset[j, r] = diverged
