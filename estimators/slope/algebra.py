"""Closed-form two-state Gaussian filtering steps over a fleet axis.

A state is a (5, ...) array (or any sequence of five arrays) with rows
``v, b, P00, P01, P11``: mean [v, β] and the symmetric covariance; the
trailing axes are the fleet axis (N,) or a stack of filters (M, N).  Every
step returns a fresh (5, ...) array, or writes into ``out``
(which must not share memory with the input state).  Transition and
measurement come from an :class:`~estimators.slope.models.AccelerationLaw` α:
f(x) = [v + Δt α(x), β], h(x) = [v, α(x)].  No ``np.linalg`` on stacks:
every 2×2 product, Cholesky factor and inverse is written out.

Cubature Kalman filter (Arasaratnam & Haykin 2009; paper §4.3): the 2n = 4
points are x ± √2 ℓ_j with ℓ_j the columns of the lower Cholesky factor of P
(the paper writes "SVD"; any square root gives the same third-degree rule,
this one matches filterpy's).  The points are **regenerated from the
predicted covariance, Q included, before the measurement update**.  With the
half-widths a = √2 ℓ₀₀, c = √2 ℓ₁₀, d = √2 ℓ₁₁ the points are

.. math::

    (v, \\beta)_{0..3} = (v + a, \\beta + c),\\ (v - a, \\beta - c),\\
    (v, \\beta + d),\\ (v, \\beta - d),

so of α only its point values α_i enter, through four moments

.. math::

    m = \\tfrac14 \\textstyle\\sum_i \\alpha_i, \\quad
    h_1 = \\tfrac12(\\alpha_0 - \\alpha_1), \\quad
    h_2 = \\tfrac12(\\alpha_2 - \\alpha_3), \\quad
    g = \\tfrac14(\\alpha_0 + \\alpha_1 - \\alpha_2 - \\alpha_3),

(α_i − m = g ± h₁ on the first pair, −g ± h₂ on the second), and the
equal-weight cubature moments are, exactly,

.. math::

    \\operatorname{Var}\\alpha = g^2 + \\tfrac12(h_1^2 + h_2^2), \\quad
    \\operatorname{Cov}(v, \\alpha) = \\tfrac12 a h_1, \\quad
    \\operatorname{Cov}(\\beta, \\alpha) = \\tfrac12 (c h_1 + d h_2),

with Var v = a²/2 = P00, Cov(v, β) = ac/2 = P01, Var β = (c² + d²)/2.  The
time update of v + Δt α then has mean v + Δt m and
P00⁻ = P00 + Δt a h₁ + Δt² Var α + Q00, P01⁻ = P01 + Δt Cov(β, α).

EKF: F = ∂f/∂x = [[1 + Δt α_v, Δt α_β], [0, 1]], H = ∂h/∂x = [[1, 0], [α_v, α_β]].

Both end in the same correction: with the cross-covariance C = P_xz, the
innovation covariance S = P_zz and ν = z − ẑ,

.. math::

    K = C S^{-1}, \\quad x^+ = x + K\\nu, \\quad P^+ = P - K C^T, \\quad
    \\text{NIS} = \\nu^T S^{-1} \\nu, \\quad
    \\log\\Lambda = -\\tfrac12(\\text{NIS} + \\log\\det S) - \\log 2\\pi .

Q and R entries may be floats or arrays broadcasting against the state rows
(one value per stacked filter).
"""

from __future__ import annotations

from typing import NamedTuple
from collections.abc import Callable, Sequence

import numpy as np

from estimators.slope.models import AccelerationLaw

State = np.ndarray | Sequence[np.ndarray]

_LOG_2PI = np.log(2.0 * np.pi)
#: Rows m, h₁, h₂, g of the point moments (module docstring) as a 4×4 map of the point values.
_MOMENTS = np.array([[0.25, 0.25, 0.25, 0.25],
                     [0.5, -0.5, 0.0, 0.0],
                     [0.0, 0.0, 0.5, -0.5],
                     [0.25, 0.25, -0.25, -0.25]])


def _new_state(like: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    return np.empty((5,) + np.shape(like)) if out is None else out


def cubature_points(state: State) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The 4 cubature points of each filter, arrays (4, ...) for v and β, and the half-widths (a, c, d)."""
    v, b, P00, P01, P11 = state
    a = np.sqrt(2.0 * P00)
    c = 2.0 * P01 / a
    d = np.sqrt(np.maximum(2.0 * P11 - c * c, 0.0))
    pv = np.empty((4,) + v.shape)
    pb = np.empty_like(pv)
    np.add(v, a, out=pv[0])
    np.subtract(v, a, out=pv[1])
    pv[2:] = v
    np.add(b, c, out=pb[0])
    np.subtract(b, c, out=pb[1])
    np.add(b, d, out=pb[2])
    np.subtract(b, d, out=pb[3])
    return pv, pb, (a, c, d)


def point_moments(values: np.ndarray) -> np.ndarray:
    """(m, h₁, h₂, g) of the point values (4, ...) as one (4, ...) array (one matrix product)."""
    return (_MOMENTS @ values.reshape(4, -1)).reshape(values.shape)


def ckf_predict(state: State, law: AccelerationLaw, dt: float, Q, out: np.ndarray | None = None) -> np.ndarray:
    """Cubature time update: propagate the points through f, add Q."""
    v, b, P00, P01, P11 = state
    pv, pb, (a, c, d) = cubature_points(state)
    m, h1, h2, g = point_moments(law.value(pv, pb))
    out = _new_state(v, out)
    np.add(v, dt * m, out=out[0])
    out[1] = b
    out[2] = P00 + dt * a * h1 + dt * dt * (g * g + 0.5 * (h1 * h1 + h2 * h2)) + Q[0]
    out[3] = P01 + dt * 0.5 * (c * h1 + d * h2)
    out[4] = 0.5 * (c * c + d * d) + Q[1]
    return out


def ckf_update(state: State, law: AccelerationLaw, z_speed: np.ndarray, z_accel: np.ndarray, R,
               out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cubature measurement update from points regenerated at the predicted state."""
    v, b, P00, P01, P11 = state
    pv, pb, (a, c, d) = cubature_points(state)
    m, h1, h2, g = point_moments(law.value(pv, pb))
    S01 = 0.5 * a * h1
    S11 = g * g + 0.5 * (h1 * h1 + h2 * h2) + R[1]
    C11 = 0.5 * (c * h1 + d * h2)
    return correct(state, cross=(P00, S01, P01, C11), innovation_cov=(P00 + R[0], S01, S11),
                   innovation=(z_speed - v, z_accel - m), out=out)


def ekf_predict(state: State, law: AccelerationLaw, dt: float, Q, out: np.ndarray | None = None) -> np.ndarray:
    """Extended Kalman time update."""
    v, b, P00, P01, P11 = state
    a_v, a_b = law.partials(v, b)
    F00 = 1.0 + dt * a_v
    F01 = dt * a_b
    out = _new_state(v, out)
    out[0] = v + dt * law.value(v, b)
    out[1] = b
    out[2] = F00 * F00 * P00 + 2.0 * F00 * F01 * P01 + F01 * F01 * P11 + Q[0]
    out[3] = F00 * P01 + F01 * P11
    out[4] = P11 + Q[1]
    return out


def ekf_update(state: State, law: AccelerationLaw, z_speed: np.ndarray, z_accel: np.ndarray, R,
               out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Extended Kalman measurement update linearised at the predicted state."""
    v, b, P00, P01, P11 = state
    a_v, a_b = law.partials(v, b)
    C01 = a_v * P00 + a_b * P01
    C11 = a_v * P01 + a_b * P11
    S11 = a_v * C01 + a_b * C11 + R[1]
    return correct(state, cross=(P00, C01, P01, C11), innovation_cov=(P00 + R[0], C01, S11),
                   innovation=(z_speed - v, z_accel - law.value(v, b)), out=out)


def correct(state: State, *, cross, innovation_cov, innovation,
            out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kalman correction (module docstring); returns (state, NIS, log-likelihood).

    ``cross`` = (C00, C01, C10, C11): C = P_xz, rows v, β, columns v_w, a_x;
    ``innovation_cov`` = (S00, S01, S11) of the symmetric S = P_zz; ``innovation`` = (ν0, ν1) = z − ẑ.
    """
    C00, C01, C10, C11 = cross
    S00, S01, S11 = innovation_cov
    nu0, nu1 = innovation
    det = S00 * S11 - S01 * S01
    i00 = S11 / det
    i01 = -S01 / det
    i11 = S00 / det
    K00 = C00 * i00 + C01 * i01
    K01 = C00 * i01 + C01 * i11
    K10 = C10 * i00 + C11 * i01
    K11 = C10 * i01 + C11 * i11
    v, b, P00, P01, P11 = state
    out = _new_state(v, out)
    out[0] = v + K00 * nu0 + K01 * nu1
    out[1] = b + K10 * nu0 + K11 * nu1
    out[2] = P00 - (K00 * C00 + K01 * C01)
    out[3] = P01 - (K00 * C10 + K01 * C11)
    out[4] = P11 - (K10 * C10 + K11 * C11)
    nis = nu0 * nu0 * i00 + 2.0 * nu0 * nu1 * i01 + nu1 * nu1 * i11
    return out, nis, -0.5 * (nis + np.log(det)) - _LOG_2PI


class Algebra(NamedTuple):
    """A filter algebra: its time update and its measurement update (as :func:`ckf_predict`, :func:`ckf_update`)."""

    name: str
    predict: Callable[..., np.ndarray]
    update: Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]


#: The cubature rule (CKF).
CUBATURE = Algebra("ckf", ckf_predict, ckf_update)
#: The linearisation at the predicted state (EKF).
LINEARISED = Algebra("ekf", ekf_predict, ekf_update)
#: The algebras by name.
METHODS = {algebra.name: algebra for algebra in (CUBATURE, LINEARISED)}
