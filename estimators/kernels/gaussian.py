"""Scalar twins of :mod:`estimators.slope.models` (the acceleration law) and :mod:`estimators.slope.algebra`.

One slot, one model: a law is the tuple ``(drive, drag, amplitude, phase, general)``
of :class:`~estimators.slope.models.AccelerationLaw` for that slot,

.. math::

    \\alpha(v, \\beta) = \\mathrm{drive} - k\\, v|v| - A \\sin(\\beta + \\varphi)
    \\quad (\\text{general}), \\qquad
    \\alpha(v, \\beta) = \\mathrm{drive} - A \\sin\\beta \\quad (\\text{kinematic filter}),

with k the drag per mass, A = g√(1 + f²) and φ = atan f.  A state is the
tuple (v, β, P00, P01, P11).  Every expression keeps the operand order of
the numpy reference, so the results are bit-identical to it (the cubature
point moments there are one matrix product with power-of-two weights,
which sums the four terms in order, ((t₀ + t₁) + t₂) + t₃, except for one
slot, a matrix-vector product, which sums pairs, (t₀ + t₂) + (t₁ + t₃):
``pairwise`` follows that, chosen by the number of slots of the state).
"""

from __future__ import annotations

import math

from estimators.base import GRAVITY
from estimators.kernels import njit

#: log 2π of the Gaussian log-likelihood.
LOG_2PI = math.log(2.0 * math.pi)


@njit
def law_value(v, beta, drive, drag, amplitude, phase, general):
    """α(v, β) of one law (module docstring), m/s²."""
    if not general:
        return drive - math.sin(beta) * amplitude
    grade = math.sin(beta + phase) * amplitude
    return (drive - (v * abs(v)) * drag) - grade


@njit
def law_partials(v, beta, drag, amplitude, phase, general):
    """(∂α/∂v, ∂α/∂β) = (−2k|v|, −A cos(β + φ))."""
    angle = beta + phase if general else beta
    return (-2.0 * drag) * abs(v), (-amplitude) * math.cos(angle)


@njit
def law_slope_for(v, accel, drive, drag, amplitude, phase, max_slope):
    """The slope within ±``max_slope`` at which the law predicts ``accel`` (``AccelerationLaw.slope_for``)."""
    grade = ((drive - (drag * v) * abs(v)) - accel) / amplitude
    if grade < -1.0:
        grade = -1.0
    elif grade > 1.0:
        grade = 1.0
    slope = math.asin(grade) - phase
    if slope < -max_slope:
        return -max_slope
    if slope > max_slope:
        return max_slope
    return slope


@njit
def cubature_moments(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, pairwise):
    """Half-widths (a, c, d) of the four cubature points and the moments (m, h₁, h₂, g) of α over them, the
    four terms of each summed in order or in pairs (``pairwise``, module docstring)."""
    a = math.sqrt(2.0 * P00)
    c = (2.0 * P01) / a
    spread = 2.0 * P11 - c * c
    d = math.sqrt(spread if not spread < 0.0 else 0.0)
    a0 = law_value(v + a, beta + c, drive, drag, amplitude, phase, general)
    a1 = law_value(v - a, beta - c, drive, drag, amplitude, phase, general)
    a2 = law_value(v, beta + d, drive, drag, amplitude, phase, general)
    a3 = law_value(v, beta - d, drive, drag, amplitude, phase, general)
    if pairwise:
        m = (0.25 * a0 + 0.25 * a2) + (0.25 * a1 + 0.25 * a3)
        h1 = (0.5 * a0 + 0.0 * a2) + (-0.5 * a1 + 0.0 * a3)
        h2 = (0.0 * a0 + 0.5 * a2) + (0.0 * a1 - 0.5 * a3)
        g = (0.25 * a0 - 0.25 * a2) + (0.25 * a1 - 0.25 * a3)
        return a, c, d, m, h1, h2, g
    m = ((0.25 * a0 + 0.25 * a1) + 0.25 * a2) + 0.25 * a3
    h1 = ((0.5 * a0 - 0.5 * a1) + 0.0 * a2) + 0.0 * a3
    h2 = ((0.0 * a0 + 0.0 * a1) + 0.5 * a2) - 0.5 * a3
    g = ((0.25 * a0 + 0.25 * a1) - 0.25 * a2) - 0.25 * a3
    return a, c, d, m, h1, h2, g


@njit
def ckf_predict(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, dt, q_v, q_b, pairwise):
    """Cubature time update (``algebra.ckf_predict``) of one slot."""
    a, c, d, m, h1, h2, g = cubature_moments(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, pairwise)
    return (v + dt * m, beta,
            ((P00 + (dt * a) * h1) + (dt * dt) * (g * g + 0.5 * (h1 * h1 + h2 * h2))) + q_v,
            P01 + (dt * 0.5) * (c * h1 + d * h2),
            0.5 * (c * c + d * d) + q_b)


@njit
def ekf_predict(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, dt, q_v, q_b):
    """Extended Kalman time update (``algebra.ekf_predict``) of one slot."""
    a_v, a_b = law_partials(v, beta, drag, amplitude, phase, general)
    F00 = 1.0 + dt * a_v
    F01 = dt * a_b
    return (v + dt * law_value(v, beta, drive, drag, amplitude, phase, general), beta,
            ((F00 * F00 * P00 + 2.0 * F00 * F01 * P01) + F01 * F01 * P11) + q_v,
            F00 * P01 + F01 * P11,
            P11 + q_b)


@njit
def correct(v, beta, P00, P01, P11, C00, C01, C10, C11, S00, S01, S11, nu0, nu1):
    """Kalman correction (``algebra.correct``): the corrected state, NIS and log-likelihood."""
    det = S00 * S11 - S01 * S01
    i00 = S11 / det
    i01 = -S01 / det
    i11 = S00 / det
    K00 = C00 * i00 + C01 * i01
    K01 = C00 * i01 + C01 * i11
    K10 = C10 * i00 + C11 * i01
    K11 = C10 * i01 + C11 * i11
    nis = nu0 * nu0 * i00 + 2.0 * nu0 * nu1 * i01 + nu1 * nu1 * i11
    return ((v + K00 * nu0) + K01 * nu1, (beta + K10 * nu0) + K11 * nu1,
            P00 - (K00 * C00 + K01 * C01), P01 - (K00 * C10 + K01 * C11), P11 - (K10 * C10 + K11 * C11),
            nis, -0.5 * (nis + math.log(det)) - LOG_2PI)


@njit
def ckf_update(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, z_speed, z_accel, r_v, r_a,
               pairwise):
    """Cubature measurement update (``algebra.ckf_update``) from points regenerated at the predicted state."""
    a, c, d, m, h1, h2, g = cubature_moments(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, pairwise)
    S01 = (0.5 * a) * h1
    S11 = (g * g + 0.5 * (h1 * h1 + h2 * h2)) + r_a
    C11 = 0.5 * (c * h1 + d * h2)
    return correct(v, beta, P00, P01, P11, P00, S01, P01, C11, P00 + r_v, S01, S11, z_speed - v, z_accel - m)


@njit
def ekf_update(v, beta, P00, P01, P11, drive, drag, amplitude, phase, general, z_speed, z_accel, r_v, r_a):
    """Extended Kalman measurement update (``algebra.ekf_update``) linearised at the predicted state."""
    a_v, a_b = law_partials(v, beta, drag, amplitude, phase, general)
    C01 = a_v * P00 + a_b * P01
    C11 = a_v * P01 + a_b * P11
    S11 = (a_v * C01 + a_b * C11) + r_a
    return correct(v, beta, P00, P01, P11, P00, C01, P01, C11, P00 + r_v, C01, S11, z_speed - v,
                   z_accel - law_value(v, beta, drive, drag, amplitude, phase, general))


@njit
def dynamic_law(mass, traction, yaw_coupling, cornering, aero, rolling, traction_known, accel):
    """The dynamic model's law of one slot before the compensator (``DynamicModel.law``).

    Returns (drive, drag, amplitude, phase, defined): where the dynamic law is
    undefined the kinematic one with k = f = 0 (``defined`` False).
    """
    drive = (traction / mass + yaw_coupling) - cornering
    drag = aero / mass
    defined = (math.isfinite(drive) and math.isfinite(drag) and math.isfinite(rolling) and mass > 0.0
               and traction_known)
    if not defined:
        drive, drag, rolling = accel, 0.0, 0.0
    return drive, drag, GRAVITY * math.sqrt(1.0 + rolling * rolling), math.atan(rolling), defined


@njit
def compensator(drive, drag, amplitude, phase, spread_w0, spread_w1, sin_steer, mass, v_prev, beta_prev,
                z_speed, z_accel, dt, r_v, r_a):
    """Compensator acceleration e of the uncompensated dynamic law (``DynamicModel.correction``), m/s²."""
    s = (spread_w0 + spread_w1 * (sin_steer * sin_steer)) / (mass * mass)
    alpha = law_value(v_prev, beta_prev, drive, drag, amplitude, phase, True)
    alpha_v = (-2.0 * drag) * abs(v_prev)
    u1 = 1.0 + dt * alpha_v
    delta0 = (z_speed - v_prev) - dt * alpha
    delta1 = (z_accel - alpha) - dt * alpha_v * alpha
    projected = dt * delta0 / r_v + u1 * delta1 / r_a
    norm = dt * dt / r_v + u1 * u1 / r_a
    return s * projected / (1.0 + s * norm)
