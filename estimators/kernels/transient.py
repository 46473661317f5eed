r"""Kernel of the mass from force transients (:class:`~estimators.mass.transient.ShiftMass`).

Packed state rows ``state[j, :, s]`` (:data:`SHIFT_STATE`): A, B, events counted, samples since the shift
started, the block in progress (regime, gear ratio, start time, m_rot and the running sums n, Στ, Στ², Σv,
Στv, ΣτF, Στ²F) and the summaries (â, σ_a², y, F̃, t̄, m_rot) of the chain's two last blocks P and S;
``flags[j, :, s]`` whether P and S exist.  The drivetrain terms of each row (the gear-imposed engine speed,
m_rot closed and open, the drag k v|v|) hold no state, so numpy computes them for all rows at once
(:func:`~estimators.mass.transient.drivetrain_terms`); a row then runs ``ShiftMass._reference_step`` of its
slot: the sample's regime, the end of the block in progress where the regime or the gear changes, the chain
break, the new sample's sums, the end of a full block, and the reported estimate.  A completed block of n ≥ 3
samples gives

.. math::

    \hat a = \frac{\sum \tau v - \sum\tau \sum v / n}{\sum\tau^2 - (\sum\tau)^2 / n}, \quad
    \tilde F = \frac{T \sum\tau F' - \sum\tau^2 F'}{T \sum\tau - \sum\tau^2}, \quad T = n\Delta t ,

and with the two before it the event φ = Σ c_w â_w, y = Σ c_w y_w that updates A and B (the reference's
module docstring), every sum in the reference's order.  Divisions follow IEEE 754 as numpy's do
(:func:`divide`: ±∞ or NaN for a zero divisor, where numba would raise).
"""

from __future__ import annotations

import math

import numpy as np

from estimators.kernels import njit
from estimators.kernels.mass import clip
from estimators.mass import ENGAGED, MIN_BLOCK_SAMPLES, NO_BLOCK, SHIFT, SHIFT_EDGE

#: Columns of a ShiftMass parameter row (σ_v² and σ_F² squared by Python, as the reference squares them).
SHIFT_PARAMS = ("block_s", "shift_edge_s", "min_snr", "wheel_speed_var", "force_var", "huber_k", "min_events",
                "max_relative_std", "max_clutch_slip", "min_speed", "mass_lower", "mass_upper")
#: The packed float state rows, in the order of the reference's attributes.
SHIFT_STATE = ("info", "moment", "events", "shift_samples", "regime", "gear", "start_s", "block_rot_mass",
               "n", "s_t", "s_tt", "s_v", "s_tv", "s_tf", "s_ttf",
               *(f"{role}_{name}" for role in ("prev", "last")
                 for name in ("accel", "accel_var", "force_y", "force", "time", "rot_mass")))
_INFO, _MOMENT, _EVENTS, _SHIFT_SAMPLES, _REGIME, _GEAR, _START, _ROT = range(8)
_N, _S_T, _S_TT, _S_V, _S_TV, _S_TF, _S_TTF = range(8, 15)
_PREV, _LAST = 15, 21  # first rows of the summaries of P and S: â, σ_a², y, F̃, t̄, m_rot
_SUMMARY_ROWS = 6
_FLOAT_MAX = 1.7976931348623157e308  # numpy.nan_to_num's stand-in for +∞


@njit
def divide(a, b):
    """a / b as numpy divides floats: ±∞ for a nonzero a over ±0, NaN for 0/0 and NaN/0."""
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


@njit
def root(x):
    """√x, NaN for x < 0 (``numpy.sqrt``)."""
    return math.sqrt(x) if x >= 0.0 else math.nan


@njit
def finite_rot_mass(x):
    """``numpy.nan_to_num(x, nan=0.0)`` of one float."""
    if x != x:
        return 0.0
    if x == math.inf:
        return _FLOAT_MAX
    if x == -math.inf:
        return -_FLOAT_MAX
    return x


@njit
def regime_of(p, x, active, speed, brake, shifting, traction, engine_rpm, wheel_rpm, dt):
    """The sample's regime (``ShiftMass._samples``): ENGAGED, SHIFT_EDGE, SHIFT or NO_BLOCK."""
    slip = abs(engine_rpm - wheel_rpm) > p[8] * wheel_rpm
    moving = active and math.isfinite(speed) and speed >= p[9] and not brake
    if moving and not shifting and math.isfinite(traction) and not slip:
        return ENGAGED
    if moving and shifting:
        return SHIFT_EDGE if x[_SHIFT_SAMPLES] * dt < p[1] - 1e-9 else SHIFT
    return NO_BLOCK


@njit
def withheld(x, p, mass):
    """Too few events, A ≤ 0 or √(1/A) > max_relative_std · m̂ (``ShiftMass._withheld``)."""
    info = x[_INFO]
    return x[_EVENTS] < p[6] or not info > 0.0 or 1.0 / math.sqrt(info) > p[7] * mass


@njit
def huber_weight(z, k):
    """ψ = min(1, k / max(|z|, 1e-300)) with numpy's NaN propagation (NaN for a NaN z)."""
    size = abs(z)
    ratio = k / (size if not size <= 1e-300 else 1e-300)  # numpy.maximum keeps a NaN
    return ratio if not ratio >= 1.0 else 1.0


@njit
def count_event(x, flags, p, block):
    """The event (P, S, Q = ``block``) of a chain of three blocks; A, B and the count updated if it counts.

    ``block`` is Q's summary (â, σ_a², y, F̃, t̄, m_rot). Returns whether it counted (``ShiftMass._count_events``).
    """
    if not (flags[0] and flags[1]):
        return False
    mass = divide(x[_MOMENT], x[_INFO])
    share = divide(x[_LAST + 4] - x[_PREV + 4], block[4] - x[_PREV + 4])
    phi = y = expected_phi = s_phiphi = s_phiy = var = 0.0
    for w in range(3):
        c = -(1.0 - share) if w == 0 else (1.0 if w == 1 else -share)
        if w == 2:
            accel, accel_var, force_y, force, rot_mass = block[0], block[1], block[2], block[3], block[5]
        else:
            row = _PREV if w == 0 else _LAST
            accel, accel_var, force_y, force, rot_mass = x[row], x[row + 1], x[row + 2], x[row + 3], x[row + 5]
        phi = phi + c * accel
        y = y + c * force_y
        expected_phi = expected_phi + divide(c * force, mass + rot_mass)
        s_phiphi = s_phiphi + c * c * accel_var
        s_phiy = s_phiy + c * c * rot_mass * accel_var
        coupled = mass + rot_mass
        var = var + c * c * (coupled * coupled * accel_var + p[4])
    z = divide(y - mass * phi, root(var))
    supported = not withheld(x, p, mass) and not math.isnan(mass)
    weight = divide(huber_weight(z, p[5]) if supported else 1.0, var)
    if not (abs(expected_phi) >= p[2] * root(s_phiphi) and math.isfinite(weight * phi * y)):
        return False
    x[_INFO] = x[_INFO] + weight * (phi * phi - s_phiphi)
    x[_MOMENT] = x[_MOMENT] + weight * (phi * y + s_phiy)
    x[_EVENTS] = x[_EVENTS] + 1.0
    return True


@njit
def close_block(x, flags, p, dt, block):
    """End the block in progress; one of ≥ 3 samples joins the chain (``ShiftMass._close_blocks``).

    ``block`` is scratch for its summary. Returns whether its event counted.
    """
    n = x[_N]
    counted = False
    if n >= MIN_BLOCK_SAMPLES:
        span = n * dt
        spread = x[_S_TT] - divide(x[_S_T] * x[_S_T], n)
        accel = divide(x[_S_TV] - divide(x[_S_T] * x[_S_V], n), spread)
        force = divide(span * x[_S_TF] - x[_S_TTF], span * x[_S_T] - x[_S_TT])
        block[0], block[1], block[2] = accel, divide(p[3], spread), force - x[_ROT] * accel
        block[3], block[4], block[5] = force, x[_START] + 0.5 * span, x[_ROT]
        counted = count_event(x, flags, p, block)
        for k in range(_SUMMARY_ROWS):
            x[_PREV + k] = x[_LAST + k]
            x[_LAST + k] = block[k]
        flags[0] = flags[1]
        flags[1] = True
    x[_REGIME] = NO_BLOCK
    for k in range(_N, _S_TTF + 1):
        x[k] = 0.0
    return counted


@njit
def add_sample(x, t, speed, force, regime, gear, rot_mass):
    """Add a usable sample to the block in progress, starting one where there is none (``_add_sample``)."""
    if x[_REGIME] == NO_BLOCK:
        x[_START], x[_REGIME], x[_GEAR], x[_ROT] = t, regime, gear, rot_mass
    tau = t - x[_START]
    x[_N] = x[_N] + 1.0
    x[_S_T] = x[_S_T] + tau
    x[_S_TT] = x[_S_TT] + tau * tau
    x[_S_V] = x[_S_V] + speed
    x[_S_TV] = x[_S_TV] + tau * speed
    x[_S_TF] = x[_S_TF] + tau * force
    x[_S_TTF] = x[_S_TTF] + tau * tau * force


@njit
def step_slot(x, flags, p, block, t, dt, active, speed, brake, shifting, traction, gear_ratio, engine_rpm, wheel_rpm,
              coupled, wheels, drag):
    """One row of ``ShiftMass._reference_step`` on its slot's state ``x`` and ``flags``; (updated, gated)."""
    regime = regime_of(p, x, active, speed, brake, shifting, traction, engine_rpm, wheel_rpm, dt)
    engaged = regime == ENGAGED
    gear = gear_ratio if engaged else 0.0
    counted = False
    if active and x[_REGIME] != NO_BLOCK and (regime != x[_REGIME] or gear != x[_GEAR]):
        counted = close_block(x, flags, p, dt, block)
    if active and regime == NO_BLOCK:
        flags[0] = flags[1] = False
    if active:
        x[_SHIFT_SAMPLES] = x[_SHIFT_SAMPLES] + 1.0 if shifting else 0.0
    if active and regime in (ENGAGED, SHIFT):
        force = (traction if engaged else 0.0) - drag
        add_sample(x, t, speed, force, regime, gear, finite_rot_mass(coupled if engaged else wheels))
    if active and x[_REGIME] != NO_BLOCK and x[_N] * dt >= p[0] - 1e-9:
        counted = close_block(x, flags, p, dt, block) or counted
    present = active and math.isfinite(speed) and (shifting or math.isfinite(traction))
    return counted, present and regime == NO_BLOCK


@njit
def shift_rows(state, flags, params, slots, t, dt, active, speed, brake, shifting, traction, gear_ratio, engine_rpm,
               wheel_rpm, coupled, wheels, drag, out_mass, out_var, out_updated, out_gated, out_withheld):
    """Step rows of the ShiftMass variants of ``params`` (V, len(SHIFT_PARAMS)), state (V, len(SHIFT_STATE), S),
    flags (V, 2, S); the outputs (V, R): m̂ (kg) and 1/A (kg²), NaN where withheld, and the three flags."""
    block = np.empty(_SUMMARY_ROWS)
    for j in range(state.shape[0]):
        p = params[j]
        for r in range(slots.shape[0]):
            s = slots[r]
            x, f = state[j, :, s], flags[j, :, s]
            out_updated[j, r], out_gated[j, r] = step_slot(
                x, f, p, block, t[r], dt[r], active[r], speed[r], brake[r], shifting[r], traction[r], gear_ratio[r],
                engine_rpm[r], wheel_rpm[r], coupled[r], wheels[r], drag[r])
            mass = divide(x[_MOMENT], x[_INFO])
            held = withheld(x, p, mass)
            supported = not held and not math.isnan(mass)
            out_mass[j, r] = clip(mass, p[10], p[11]) if supported else math.nan
            out_var[j, r] = divide(1.0, x[_INFO]) if supported else math.nan
            out_withheld[j, r] = held
