"""Kernel of the joint mass-slope-offset EKF (:class:`~estimators.joint.JointEKF` and its calibrated twin).

Packed state rows ``state[j, :, s]``: x = v, β, b, θ (rows 0-3), P row-major
(rows 4-19, P[a, b] at 4 + 4a + b) and, for
:class:`~estimators.joint.CalibratedJointEKF`, the torque gain ĝ (row 20)
and r_min (row 21); the calibration (``start_trip``) stays numpy, outside
the kernel, and the kernel divides the force by ĝ as ``_law`` does.  The
step's law (:class:`~estimators.joint.law.JointLaw`: mode, force, rotating
mass, lateral terms) holds no state, so numpy computes it for all rows at
once; a row then runs ``JointEKF.step`` of its slot: anchor a fresh slot,
predict, the wheel-speed update, the re-anchoring, the accelerometer
update, the θ projection and the supported outputs.

numpy's ``einsum`` sums the four products of a contraction in order,
((0 + t₀) + t₁) + t₂) + t₃, except where the contracted axis is contiguous
(one slot, N = 1: the matrix-vector products of the updates and the scalar
jᵀPj), where it sums pairs, (t₀ + t₂) + (t₁ + t₃); :func:`dot4` follows
either, chosen by the number of slots of the state.
"""

from __future__ import annotations

import math

import numpy as np

from estimators.joint.law import MASS_SCALE_KG, Mode
from estimators.kernels import njit
from estimators.vehicle_dynamics import GRAVITY

#: Columns of a joint EKF's parameter row.
JOINT_PARAMS = ("r_v", "r_a", "gate_speed", "gate_accel", "q_v", "q_beta", "q_offset", "q_theta", "theta_lower",
                "theta_upper", "limit_v", "limit_beta", "limit_offset", "limit_theta", "calibrated", "accel_input_std")
_BLIND, _KINEMATIC, _SHIFT = int(Mode.BLIND), int(Mode.KINEMATIC), int(Mode.SHIFT)
_P = 4  # first row of P in the packed state
_GAIN = 20  # row of the calibrated torque gain


@njit
def dot4(a, b, pairwise):
    """Σ aᵢbᵢ over four terms in einsum's order (module docstring)."""
    if pairwise:
        return ((0.0 + a[0] * b[0]) + a[2] * b[2]) + ((0.0 + a[1] * b[1]) + a[3] * b[3])
    return (((0.0 + a[0] * b[0]) + a[1] * b[1]) + a[2] * b[2]) + a[3] * b[3]


@njit
def acceleration(x, grad, law):
    """α(x) of a law (mode, F, m_rot, k, f, v_y r_z, F_c/m, a_sen, κ); ∂α/∂x into ``grad``.

    ``JointLaw.acceleration`` of one slot, in its operand order.
    """
    mode, force, m_rot, aero, rolling, yaw, corner, accel, pitch = law
    v, beta, b, theta = x[0], x[1], x[2], x[3]
    sin_b, cos_b = math.sin(beta), math.cos(beta)
    inv_mass = theta / MASS_SCALE_KG
    rho = 1.0 / (1.0 + m_rot * inv_mass)
    drag = aero * v * abs(v)
    grade = GRAVITY * (rolling * cos_b + sin_b)
    balance_alpha = rho * (inv_mass * (force - drag) + yaw - corner - grade)
    scale = 1.0 / (1.0 + pitch)
    grad[:] = 0.0
    if mode == _KINEMATIC:
        grad[1] = -scale * GRAVITY * cos_b
        grad[2] = -scale
        return scale * (accel - b + yaw - GRAVITY * sin_b)
    if mode >= _SHIFT:
        grad[0] = -2.0 * rho * inv_mass * aero * abs(v)
        grad[1] = -rho * GRAVITY * (cos_b - rolling * sin_b)
        grad[3] = rho * ((force - drag) - m_rot * balance_alpha) / MASS_SCALE_KG
        return balance_alpha
    return 0.0


@njit
def specific_force(x, grad, law):
    """h_a(x) = (1 + κ)α − v_y r_z + g sin β + b; its gradient into ``grad`` (``JointLaw.specific_force``)."""
    alpha = acceleration(x, grad, law)
    gain = 1.0 + law[8]
    for i in range(4):
        grad[i] = grad[i] * gain
    grad[1] = grad[1] + GRAVITY * math.cos(x[1])
    grad[2] = grad[2] + 1.0
    return gain * alpha - law[5] + GRAVITY * math.sin(x[1]) + x[2]


@njit
def predict(x, P, grad, w, law, dt, q, kinematic_noise, pairwise):
    """x⁻ = x + Δt α e₀, P⁻ = F P Fᵀ + Q in place (``JointEKF._predict``); ``grad``, ``w`` scratch (4,)."""
    alpha = acceleration(x, grad, law)
    x[0] = x[0] + dt * alpha
    for i in range(4):
        grad[i] = dt * grad[i]
    for c in range(4):
        w[c] = (((0.0 + grad[0] * P[0, c]) + grad[1] * P[1, c]) + grad[2] * P[2, c]) + grad[3] * P[3, c]
    for c in range(4):
        P[0, c] = P[0, c] + w[c]
    for c in range(4):
        P[c, 0] = P[c, 0] + w[c]
    P[0, 0] = P[0, 0] + dot4(w, grad, pairwise)
    for i in range(4):
        P[i, i] = P[i, i] + q[i] * dt
    P[0, 0] = P[0, 0] + (kinematic_noise if law[0] == _KINEMATIC else 0.0)


@njit
def scalar_update(x, P, H, PH, nu, r, bound, pairwise):
    """One scalar measurement, applied in place when ν² ≤ bound·S; whether it was (``JointEKF._scalar_update``)."""
    for i in range(4):
        PH[i] = dot4(P[i], H, pairwise)
    S = dot4(H, PH, pairwise) + r
    if not nu * nu <= bound * S:
        return False
    for i in range(4):
        x[i] = x[i] + PH[i] * (nu / S)
    for a in range(4):
        for b in range(4):
            P[a, b] = P[a, b] - PH[a] * PH[b] / S
    return True


@njit
def anchor_speed(x, P, speed, r_v):
    """v = z_v with Var v = R_v, uncorrelated with the rest."""
    x[0] = speed
    for i in range(4):
        P[0, i] = 0.0
        P[i, 0] = 0.0
    P[0, 0] = r_v


@njit
def joint_step(x, P, scratch, p, law, speed, dt, kinematic_noise, pairwise):
    """A running slot's step on copies x, P (4,), (4, 4): (updated, gated, filtered) (``JointEKF.step``)."""
    grad, w, H, PH = scratch[0], scratch[1], scratch[2], scratch[3]
    predict(x, P, grad, w, law, dt, p[4:8], kinematic_noise, pairwise)
    filtered = law[0] != _BLIND
    speed_ok = speed_rejected = accel_ok = accel_rejected = False
    if filtered:
        H[:] = 0.0
        H[0] = 1.0
        speed_ok = scalar_update(x, P, H, PH, speed - x[0], p[0], p[2], pairwise)
        speed_rejected = not speed_ok
    if speed_rejected or not filtered:
        anchor_speed(x, P, speed, p[0])
    h = specific_force(x, H, law)
    if filtered and law[0] >= _SHIFT and math.isfinite(law[7]):
        accel_ok = scalar_update(x, P, H, PH, law[7] - h, p[1], p[3], pairwise)
        accel_rejected = not accel_ok
    x[3] = min(max(x[3], p[8]), p[9]) if not math.isnan(x[3]) else x[3]
    return speed_ok or accel_ok, speed_rejected or accel_rejected, filtered


@njit
def joint_rows(state, params, slots, dt, active, speed, mode, force, m_rot, aero, rolling, yaw, corner, accel,
               pitch, assumed, kinematic_noise, out_mass, out_mass_var, out_slope, out_slope_var, out_offset,
               out_offset_var, out_updated, out_gated, out_assumed, out_withheld_mass, out_withheld_slope,
               out_withheld_offset):
    """Step rows of the joint EKFs of ``params`` (V, len(JOINT_PARAMS)), state (V, 20 or 22, S)."""
    pairwise = state.shape[2] == 1
    x, P, scratch = np.empty(4), np.empty((4, 4)), np.empty((4, 4))
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            xs = state[j, :, s]
            seen = active[r] and math.isfinite(speed[r])
            fresh = seen and math.isnan(xs[0])
            if fresh:
                xs[0] = speed[r]
                for i in range(4):
                    xs[_P + i] = 0.0
                    xs[_P + 4 * i] = 0.0
                xs[_P] = p[0]
            updated = gated = filtered = False
            if seen and not fresh:
                f = force[r] / xs[_GAIN] if p[14] != 0.0 else force[r]
                law = (mode[r], f, m_rot[r], aero[r], rolling[r], yaw[r], corner[r], accel[r], pitch[r])
                for i in range(4):
                    x[i] = xs[i]
                    for k in range(4):
                        P[i, k] = xs[_P + 4 * i + k]
                updated, gated, filtered = joint_step(x, P, scratch, p, law, speed[r], dt[r],
                                                      kinematic_noise[j, r], pairwise)
                for i in range(4):
                    xs[i] = x[i]
                    for k in range(4):
                        xs[_P + 4 * i + k] = P[i, k]
            store_outputs(xs, p, j, r, out_mass, out_mass_var, out_slope, out_slope_var, out_offset, out_offset_var)
            out_withheld_mass[j, r] = xs[_P + 15] > p[13]
            out_withheld_slope[j, r] = xs[_P + 5] > p[11]
            out_withheld_offset[j, r] = xs[_P + 10] > p[12]
            out_updated[j, r] = updated
            out_gated[j, r] = gated
            out_assumed[j, r] = filtered and assumed[r]


@njit
def store_outputs(xs, p, j, r, out_mass, out_mass_var, out_slope, out_slope_var, out_offset, out_offset_var):
    """The supported estimates of a slot's state, NaN where the posterior std exceeds the limit (``_outputs``)."""
    theta, var_beta, var_offset, var_theta = xs[3], xs[_P + 5], xs[_P + 10], xs[_P + 15]
    mass = MASS_SCALE_KG / theta
    ratio = mass / theta
    supported = var_theta <= p[13]
    out_mass[j, r] = mass if supported else np.nan
    out_mass_var[j, r] = var_theta * (ratio * ratio) if supported else np.nan
    out_slope[j, r] = xs[1] if var_beta <= p[11] else np.nan
    out_slope_var[j, r] = var_beta if var_beta <= p[11] else np.nan
    out_offset[j, r] = xs[2] if var_offset <= p[12] else np.nan
    out_offset_var[j, r] = var_offset if var_offset <= p[12] else np.nan
