"""Counter-based random numbers, seeded per truck.

A truck's noise must not depend on which slot it got or which other trucks
are on the road.  Instead of one random stream per slot, every random number
is a pure function of ``(seed, truck key, sample index, channel)``:

.. math::

    u = \\operatorname{splitmix64}\\big(\\operatorname{splitmix64}(k_{\\text{truck}} \\oplus n\\,\\phi)
        + c\\,\\kappa\\big)

where :math:`k_{\\text{truck}}` is a 64-bit hash of the seed and the truck's
key, :math:`\\oplus` the bitwise exclusive or, :math:`n` the truck's own sample
counter, :math:`c` the channel number and :math:`\\phi, \\kappa` odd 64-bit
constants.  The 64 output bits give two
32-bit uniforms, which Box–Muller turns into one standard normal:

.. math::

    z = \\sqrt{-2 \\ln u_1}\\,\\cos(2\\pi u_2), \\qquad u_1 \\in (0, 1],\\ u_2 \\in [0, 1).

Everything is plain numpy on ``uint64`` arrays (integer overflow wraps, as
splitmix64 requires), a few operations per channel for the whole fleet.

References
----------
Steele, Lea & Flood (2014), "Fast splittable pseudorandom number generators",
OOPSLA — the splitmix64 finaliser.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator, Sequence

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_CHANNEL = np.uint64(0xD1B54A32D192ED03)
_S30, _S27, _S31, _S32 = (np.uint64(s) for s in (30, 27, 31, 32))
_TWO_POW_M32 = 1.0 / 4294967296.0
_LOW32 = np.uint64(0xFFFFFFFF)


def truck_keys(seed: int, keys: Sequence[str]) -> np.ndarray:
    """64-bit hash of ``(seed, key)`` for each truck key, stable across processes.

    Parameters
    ----------
    seed : int
        Experiment seed.
    keys : sequence of str
        Truck identifiers (SUMO vehicle ids).

    Returns
    -------
    ndarray of uint64, shape (len(keys),)
    """
    digests = [
        int.from_bytes(hashlib.blake2b(f"{int(seed)}\x1f{key}".encode(), digest_size=8).digest(), "little")
        for key in keys
    ]
    return np.array(digests, dtype=np.uint64)


def trip_rng(seed: int, truck_key: np.uint64) -> np.random.Generator:
    """Generator for one truck's per-trip constants (biases, scale errors)."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, int(truck_key)])


def splitmix64(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser applied elementwise to a ``uint64`` array."""
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


def counter_bits(key: np.ndarray, counter: np.ndarray, channels: np.ndarray) -> np.ndarray:
    """Random 64-bit words for every (truck, channel) at the trucks' sample counters.

    Parameters
    ----------
    key : ndarray of uint64, shape (N,)
        Per-truck hashes from :func:`truck_keys`.
    counter : ndarray of uint64, shape (N,)
        Per-truck sample index.
    channels : ndarray of uint64, shape (C,)
        Channel numbers.

    Returns
    -------
    ndarray of uint64, shape (N, C)
    """
    with np.errstate(over="ignore"):
        base = splitmix64(key ^ (counter * _GOLDEN))
        return splitmix64(base[:, None] + channels[None, :] * _CHANNEL)


def uniforms(key: np.ndarray, counter: np.ndarray, channels: np.ndarray) -> np.ndarray:
    """Uniform numbers in [0, 1), shape (N, C), from the high 32 bits of :func:`counter_bits`."""
    return (counter_bits(key, counter, channels) >> _S32).astype(np.float64) * _TWO_POW_M32


def normals(key: np.ndarray, counter: np.ndarray, channels: np.ndarray) -> np.ndarray:
    """Standard normal numbers, shape (N, C), by Box–Muller on two 32-bit uniforms."""
    bits = counter_bits(key, counter, channels)
    u1 = ((bits >> _S32).astype(np.float64) + 1.0) * _TWO_POW_M32
    u2 = (bits & _LOW32).astype(np.float64) * _TWO_POW_M32
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def sample_groups(sample: np.ndarray, every: int = 1) -> Iterator[tuple[int, np.ndarray]]:
    """(n, the rows whose sample index is n, ascending) for n = 0, every, 2·every, … up to the largest index.

    Steps a per-trip recursion over rows of whole trips (one sample index per row) sample by sample,
    every trip at once.
    """
    if not len(sample):
        return
    order = np.argsort(sample, kind="stable")
    ordered = sample[order]
    values = np.arange(0, int(ordered[-1]) + 1, every, dtype=ordered.dtype)
    for n, lo, hi in zip(values, np.searchsorted(ordered, values, "left"), np.searchsorted(ordered, values, "right")):
        yield int(n), order[lo:hi]
