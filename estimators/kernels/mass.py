"""Kernels of the mass estimators: FFRLS/MFFRLS (plain, scale-relative, high-passed), MFFRLS with offset, RLS_MF.

Packed state rows ``state[j, :, s]``: FFRLS/MFFRLS θ, P (ScaledMFFRLS: and
the residual MAD); ExcitedMFFRLS θ, P, y^hp, φ^hp, previous y, previous φ;
MFFRLSOffset θ, c, J00, J01, J11, φ count, φ sum, φ square sum
(ScaledMFFRLSOffset: and the MAD; ``free[j, 0, s]``, the latched offset
switch); RLSMultipleForgetting θ₁, θ₂, P00, P01, P11, previous wheel speed.
A row runs the reference step of its slot (``FFRLS.step``,
``ExcitedMFFRLS._signals``, ``MFFRLSOffset.step``, the scaled kinds'
threshold and scale recursion, ``RLSMultipleForgetting.step``) on the
frame's shared features: y = F_t − ½ρC_dA v², φ = a_sen + f g and their
presence mask.  FFRLS is MFFRLS with c = ∞ (ψ = 1 exactly); the scaled
kinds (a MAD row in the state) use c = k_H MAD / 0.6745 instead of a fixed c.
"""

from __future__ import annotations

import math

from estimators.base import GRAVITY
from estimators.kernels import njit
from estimators.mass import MAD_PER_SIGMA

#: Columns of an FFRLS/MFFRLS parameter row (OFFSET_PARAMS: MFFRLSOffset's, five more).
RLS_PARAMS = ("forgetting", "huber_c", "mass_lower", "mass_upper", "min_speed", "min_excitation", "gate_brake",
              "gate_shifting", "sign_agreement", "residual_var")
OFFSET_PARAMS = (*RLS_PARAMS, "prior_mass_information", "prior_offset_information", "initial_mass",
                 "min_spread_squared", "min_samples")
#: The scaled kinds' two more columns (k_H, γ = 1 − λ_s); ExcitedMFFRLS's one more (τ of the high-pass filters).
SCALED_RLS_PARAMS = (*RLS_PARAMS, "huber_k", "scale_step")
SCALED_OFFSET_PARAMS = (*OFFSET_PARAMS, "huber_k", "scale_step")
EXCITED_PARAMS = (*RLS_PARAMS, "highpass_time_constant")
#: Columns of an RLSMultipleForgetting parameter row.
RLS_MF_PARAMS = ("forgetting_mass", "forgetting_grade", "mass_lower", "mass_upper", "min_speed", "gate_brake",
                 "gate_shifting", "residual_var", "forgetting_cross", "sin_slope_bound")


@njit
def motion_gate(speed, brake, shifting, min_speed, gate_brake, gate_shifting):
    """At or above ``min_speed``, not braking (if gated), not shifting (if gated) (``FrameFeatures.motion_gate``)."""
    return speed >= min_speed and not (gate_brake != 0.0 and brake) and not (gate_shifting != 0.0 and shifting)


@njit
def supervised(p, present, speed, brake, shifting, excitation, force):
    """``MassSupervision.accept`` of one present sample, columns of ``p`` as :data:`RLS_PARAMS`."""
    return (present and motion_gate(speed, brake, shifting, p[4], p[6], p[7]) and abs(excitation) >= p[5]
            and (p[8] == 0.0 or force * excitation > 0.0))


@njit
def clip(value, lower, upper):
    """``numpy.clip`` of one float (NaN stays NaN)."""
    if value < lower:
        return lower
    if value > upper:
        return upper
    return value


@njit
def huber(residual, c):
    """ψ = min(1, c / max(|r|, 1e-300))."""
    return min(1.0, c / max(abs(residual), 1e-300))


@njit
def track_scale(mad, residual, gamma):
    """MAD·exp(γ·sign(|r| − MAD)) (``_ScaledHuber._track_scale``)."""
    d = abs(residual) - mad
    sign = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else (0.0 if d == 0.0 else math.nan))
    return mad * math.exp(gamma * sign)


@njit
def rls_update(theta, P, y, phi, c, p):
    """One accepted sample of ``FFRLS.step``: the new (θ, P) with ψ = min(1, c/|r|), r = y − φθ."""
    lam = p[0]
    residual = y - phi * theta
    psi = huber(residual, c)
    gain = P * phi / (lam + phi * phi * P)
    return clip(theta + gain * psi * residual, p[2], p[3]), (1.0 - psi * gain * phi) * P / lam


@njit
def rls_rows(state, params, slots, speed, brake, shifting, y, phi, present, out_mass, out_var, out_updated, out_gated):
    """Step rows of the FFRLS/MFFRLS variants of ``params`` (V, len(RLS_PARAMS)), state (V, 2, S); the scaled
    ones with ``params`` (V, len(SCALED_RLS_PARAMS)), state (V, 3, S)."""
    scaled = state.shape[1] == 3
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            accept = supervised(p, present[r], speed[r], brake[r], shifting[r], phi[r], y[r])
            if accept:
                theta = state[j, 0, s]
                c = p[10] * (state[j, 2, s] / MAD_PER_SIGMA) if scaled else p[1]
                state[j, 0, s], state[j, 1, s] = rls_update(theta, state[j, 1, s], y[r], phi[r], c, p)
                if scaled:
                    state[j, 2, s] = track_scale(state[j, 2, s], y[r] - phi[r] * theta, p[11])
            out_mass[j, r] = state[j, 0, s]
            out_var[j, r] = state[j, 1, s] * p[9]
            out_updated[j, r] = accept
            out_gated[j, r] = present[r] and not accept


@njit
def highpass(x, p, dt, active, present, speed, brake, shifting, y, phi):
    """(y^hp, φ^hp, accept) of ``ExcitedMFFRLS._signals``; advances the filters in x[2:6] or restarts them."""
    usable = present and motion_gate(speed, brake, shifting, p[4], p[6], p[7])
    a = p[10] / (p[10] + dt)
    fresh = math.isnan(x[4])
    y_hp = 0.0 if fresh else a * (x[2] + y - x[4])
    phi_hp = 0.0 if fresh else a * (x[3] + phi - x[5])
    if usable:
        x[2], x[3], x[4], x[5] = y_hp, phi_hp, y, phi
    elif active:
        x[2] = x[3] = x[4] = x[5] = math.nan
    return y_hp, phi_hp, usable and not fresh and supervised(p, True, speed, brake, shifting, phi_hp, y_hp)


@njit
def excited_rows(state, params, slots, dt, active, speed, brake, shifting, y, phi, present, out_mass, out_var,
                 out_updated, out_gated):
    """Step rows of the ExcitedMFFRLS variants of ``params`` (V, len(EXCITED_PARAMS)), state (V, 6, S)."""
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            x = state[j, :, slots[r]]
            y_hp, phi_hp, accept = highpass(x, p, dt[r], active[r], present[r], speed[r], brake[r], shifting[r],
                                            y[r], phi[r])
            if accept:
                x[0], x[1] = rls_update(x[0], x[1], y_hp, phi_hp, p[1], p)
            out_mass[j, r] = x[0]
            out_var[j, r] = x[1] * p[9]
            out_updated[j, r] = accept
            out_gated[j, r] = present[r] and not accept


@njit
def offset_update(x, p, y, phi, huber_c):
    """One accepted sample of ``MFFRLSOffset.step`` on the state rows ``x``, columns of ``p`` as :data:`OFFSET_PARAMS`,
    with the Huber threshold ``huber_c``.

    Returns the new (θ, c, J00, J01, J11, count, sum, square sum) and whether φ has now varied enough.
    """
    lam, prior_m, prior_c = p[0], p[10], p[11]
    theta, c, J00, J01, J11 = x[0], x[1], x[2], x[3], x[4]
    residual = (y - phi * theta) - c
    psi = huber(residual, huber_c)
    count = lam * x[5] + psi
    total = lam * x[6] + psi * phi
    squares = lam * x[7] + psi * phi * phi
    mean = total / count
    spread_ok = squares / count - mean * mean >= p[13]
    det = J00 * J11 - J01 * J01
    s = (J11 * phi * phi - 2.0 * J01 * phi + J00) / det
    w = lam * psi / (lam + (1.0 - psi) * s)
    new00 = (lam * J00 + (1.0 - lam) * prior_m) + w * phi * phi
    new01 = lam * J01 + w * phi
    new11 = (lam * J11 + (1.0 - lam) * prior_c) + w
    g0 = ((1.0 - lam) * prior_m) * (p[12] - theta) + w * phi * residual
    g1 = (-(1.0 - lam) * prior_c) * c + w * residual
    det = new00 * new11 - new01 * new01
    new_theta = theta + (new11 * g0 - new01 * g1) / det
    new_c = c + (new00 * g1 - new01 * g0) / det
    projected = clip(new_theta, p[2], p[3])
    new_c -= new01 / new11 * (projected - new_theta)
    return (projected, new_c, new00, new01, new11, count, total, squares), spread_ok and count >= p[14]


@njit
def offset_rows(state, free, params, slots, speed, brake, shifting, y, phi, present, out_mass, out_var, out_offset,
                out_updated, out_gated):
    """Step rows of the MFFRLSOffset variants of ``params`` (V, len(OFFSET_PARAMS)), state (V, 8, S), free (V, 1, S);
    the scaled ones with ``params`` (V, len(SCALED_OFFSET_PARAMS)), state (V, 9, S)."""
    scaled = state.shape[1] == 9
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            x = state[j, :, s]
            accept = supervised(p, present[r], speed[r], brake[r], shifting[r], phi[r], y[r] - x[1])
            if accept:
                residual = y[r] - phi[r] * x[0] - x[1]
                new, varied = offset_update(x, p, y[r], phi[r], p[15] * (x[8] / MAD_PER_SIGMA) if scaled else p[1])
                for k in range(8):
                    x[k] = new[k]
                free[j, 0, s] = free[j, 0, s] or varied
                if scaled:
                    x[8] = track_scale(x[8], residual, p[16])
            theta, c, J00, J01, J11 = x[0], x[1], x[2], x[3], x[4]
            frozen = not free[j, 0, s]
            out_mass[j, r] = clip(theta + (1.0 if frozen else 0.0) * (J01 / J00 * c), p[2], p[3])
            out_var[j, r] = p[9] * (1.0 / J00 if frozen else J11 / (J00 * J11 - J01 * J01))
            out_offset[j, r] = 0.0 if frozen else -c / theta
            out_updated[j, r] = accept
            out_gated[j, r] = present[r] and not accept


@njit
def rls_mf_rows(state, params, slots, dt, active, speed, brake, shifting, force, rolling_accel, out_mass, out_var,
                out_slope, out_slope_var, out_updated, out_gated):
    """Step rows of the RLSMultipleForgetting variants of ``params`` (V, len(RLS_MF_PARAMS)), state (V, 6, S)."""
    u2 = -GRAVITY
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            x = state[j, :, s]
            y = (speed[r] - x[5]) / dt[r] + rolling_accel[r]
            u1 = force[r]
            present = active[r] and math.isfinite(y) and math.isfinite(u1)
            accept = present and motion_gate(speed[r], brake[r], shifting[r], p[4], p[5], p[6]) and abs(u1) >= 0.0
            if accept:
                P00, P01, P11 = x[2], x[3], x[4]
                e = (y - u1 * x[0]) - u2 * x[1]
                Pu0 = P00 * u1 + P01 * u2
                Pu1 = P01 * u1 + P11 * u2
                den = (1.0 + u1 * Pu0) + u2 * Pu1
                x[0] = clip(x[0] + Pu0 / den * e, 1.0 / p[3], 1.0 / p[2])
                x[1] = clip(x[1] + Pu1 / den * e, -p[9], p[9])
                x[2] = (P00 - Pu0 * Pu0 / den) / p[0]
                x[3] = (P01 - Pu0 * Pu1 / den) / p[8]
                x[4] = (P11 - Pu1 * Pu1 / den) / p[1]
            if active[r]:
                x[5] = speed[r]
            out_mass[j, r] = 1.0 / x[0]
            out_var[j, r] = p[7] * x[2] / math.pow(x[0], 4.0)
            out_slope[j, r] = math.asin(x[1])
            out_slope_var[j, r] = p[7] * x[4] / (1.0 - x[1] * x[1])
            out_updated[j, r] = accept
            out_gated[j, r] = present and not accept
