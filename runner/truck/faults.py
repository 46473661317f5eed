"""Fault injection on sensor frames: outliers, noise bursts, dropouts, stuck values.

A :class:`FaultSpec` (one ``[[faults]]`` table of the experiment file) names
a frame signal, a kind and when it strikes.  Times are **seconds since the
truck's own departure** (its first frame after assign), so the paper's cases
("outliers at ≈ 28 s and ≈ 57 s, noise bursts 32–37 s and 90–95 s") read the
same for every truck whenever it enters the network.

An event that starts at :math:`t_0` and lasts :math:`d` covers the samples
with :math:`t_0 \\le t - t_{dep} < t_0 + \\max(d, \\Delta t)`; a zero duration
is one sample.  Events come either from ``times_s`` (listed starts) or from
``rate_per_h`` (a Bernoulli start with probability
:math:`\\lambda \\Delta t / 3600` per sample outside an event, counter-seeded
per truck, i.e. a Poisson process of rate λ per hour of driving).

Kinds (applied in spec order, in place):

* ``outlier``: x + magnitude (signal units);
* ``burst``: x + sigma·n, n standard normal;
* ``dropout``: NaN;
* ``stuck``: the last value before the event, held.

Which trucks: all (default), a seeded ``share`` of them, or the listed
``truck_ids``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from estimators.frame import SIGNALS, Frame

from runner.truck.noise import normals, sample_groups, truck_keys, uniforms

KINDS = ("outlier", "burst", "dropout", "stuck")
_TIME_TOL = 1e-6
_SHARE_CHANNEL = np.array([0x5EED], dtype=np.uint64)
#: Noise channel of the rate events' start draws: this plus the spec's index.
_RATE_CHANNEL = 1000


@dataclass(frozen=True)
class FaultSpec:
    """One kind of fault on one signal.

    Attributes
    ----------
    kind : {"outlier", "burst", "dropout", "stuck"}
    signal : str
        A float signal of :class:`estimators.frame.Frame` (``SIGNALS``).
    times_s : tuple of float
        Event starts, s since departure (exclusive with ``rate_per_h``).
    rate_per_h : float
        Events per hour of driving (exclusive with ``times_s``).
    duration_s : float
        Event length, s; 0 = one sample.
    magnitude : float
        Outlier offset, in the signal's units (``outlier`` only, non-zero).
    sigma : float
        Extra noise σ of a burst (``burst`` only, > 0).
    share : float
        Fraction of trucks affected, in [0, 1] (seeded per truck).
    truck_ids : tuple of str
        Affect only these trucks (overrides ``share``).
    name : str
        Key of its truth flag; default ``"<kind>:<signal>"``.
    """

    kind: str
    signal: str
    times_s: tuple[float, ...] = ()
    rate_per_h: float = 0.0
    duration_s: float = 0.0
    magnitude: float = 0.0
    sigma: float = 0.0
    share: float = 1.0
    truck_ids: tuple[str, ...] = ()
    name: str = ""

    def __post_init__(self):
        def bad(field_name, why):
            raise ValueError(f"fault {self.label!r}: '{field_name}' = {getattr(self, field_name)!r} {why}")

        if not isinstance(self.name, str):
            raise ValueError(f"fault: 'name' = {self.name!r} must be a string")
        if self.kind not in KINDS:
            bad("kind", f"is not one of {KINDS}")
        if self.signal not in SIGNALS:
            bad("signal", f"is not one of {SIGNALS}")
        if not isinstance(self.times_s, (list, tuple)) or not all(_is_number(x) for x in self.times_s):
            bad("times_s", "must be a list of times in s")
        if not isinstance(self.truck_ids, (list, tuple)) or not all(isinstance(x, str) for x in self.truck_ids):
            bad("truck_ids", "must be a list of truck ids")
        object.__setattr__(self, "times_s", tuple(float(x) for x in self.times_s))
        object.__setattr__(self, "truck_ids", tuple(self.truck_ids))
        for number in ("rate_per_h", "duration_s", "magnitude", "sigma", "share"):
            if not (_is_number(getattr(self, number)) and math.isfinite(getattr(self, number))):
                bad(number, "is not a finite number")
        if bool(self.times_s) == (self.rate_per_h > 0):
            bad("times_s", f"and 'rate_per_h' = {self.rate_per_h!r}: give exactly one of them (rate > 0)")
        if self.rate_per_h < 0:
            bad("rate_per_h", "must be >= 0")
        if any(not math.isfinite(x) or x < 0 for x in self.times_s):
            bad("times_s", "must be finite times >= 0")
        if self.duration_s < 0:
            bad("duration_s", "must be >= 0")
        if not 0.0 <= self.share <= 1.0:
            bad("share", "must be in [0, 1]")
        if self.kind == "outlier" and self.magnitude == 0:
            bad("magnitude", "must be non-zero for an outlier")
        if self.kind == "burst" and self.sigma <= 0:
            bad("sigma", "must be > 0 for a burst")

    @property
    def label(self) -> str:
        """The truth-flag key: ``name`` or ``"<kind>:<signal>"``."""
        return self.name or f"{self.kind}:{self.signal}"

    @classmethod
    def from_dict(cls, table: dict, source: str = "[[faults]]") -> FaultSpec:
        """Build from a plain dict (one ``[[faults]]`` table).

        Raises
        ------
        ValueError
            Unknown or missing key, or an invalid value; the message names
            ``source``, the key and the value.
        """
        if not isinstance(table, dict):
            raise ValueError(f"{source} = {table!r} must be a table {{kind = ..., signal = ..., ...}}")
        known = {f.name for f in fields(cls)}
        for key, value in table.items():
            if key not in known:
                raise ValueError(f"{source}: unknown fault key {key!r} (= {value!r}); known keys: {sorted(known)}")
        for key in ("kind", "signal"):
            if key not in table:
                raise ValueError(f"{source}: missing fault key '{key}'")
        try:
            return cls(**table)
        except (ValueError, TypeError) as err:
            raise ValueError(f"{source}: {err}") from None


def _scheduled(since: np.ndarray, starts: np.ndarray, length: float) -> np.ndarray:
    """Whether an event listed at ``starts`` covers each time ``since`` departure: t0 ≤ t < t0 + length."""
    offset = since[:, None] - starts[None, :]
    return ((offset >= -_TIME_TOL) & (offset < length - _TIME_TOL)).any(axis=1)


def _rate_event_step(remaining_s: np.ndarray, draw: np.ndarray, chance: np.ndarray | float,
                     length_s: np.ndarray | float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One sample of rate-driven events: (whether an event covers the sample, its remaining time after it, s).

    An event starts where none runs (remaining ≤ tolerance) and the sample's
    uniform ``draw`` is below ``chance`` = λΔt/3600; it then runs for
    ``length_s`` = max(duration, Δt); each sample takes ``dt`` off its
    remaining time.  The arguments broadcast (one element per spec and truck).
    """
    begin = (remaining_s <= _TIME_TOL) & (draw < chance)
    remaining = np.where(begin, length_s, remaining_s)
    return remaining > _TIME_TOL, np.maximum(remaining - dt, 0.0)


def _rate_draws(key: np.ndarray, sample: np.ndarray, spec_indices: np.ndarray) -> np.ndarray:
    """(N, specs): the uniform deciding a rate event's start, per truck key and sample (channel 1000 + spec index)."""
    return uniforms(key, sample, (_RATE_CHANNEL + spec_indices).astype(np.uint64))


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def paper_faults() -> list[FaultSpec]:
    """The paper's cases (Liu 2025, §5): one-sample outliers at 28 s and 57 s on
    the CAN torque (+1500 N·m) and the accelerometer (+3 m/s²), and noise bursts
    (σ = 0.5 m/s²) on the accelerometer during 32–37 s and 90–95 s.

    At the paper's mean excitation φ̄ ≈ 0.4 m/s² a +1500 N·m torque spike is a
    regression residual of several tonnes-equivalent, which makes a plain
    FFRLS jump visibly while the Huber weight of MFFRLS (c = 200) caps it.
    """
    return [
        FaultSpec(kind="outlier", signal="engine_torque_Nm", times_s=(28.0, 57.0), magnitude=1500.0,
                  name="outlier:engine_torque_Nm"),
        FaultSpec(kind="outlier", signal="accel_long_mps2", times_s=(28.0, 57.0), magnitude=3.0,
                  name="outlier:accel_long_mps2"),
        FaultSpec(kind="burst", signal="accel_long_mps2", times_s=(32.0, 90.0), duration_s=5.0, sigma=0.5,
                  name="burst:accel_long_mps2"),
    ]


class FaultInjector:
    """Applies a list of fault specs to frames of ``n_slots`` trucks.

    Parameters
    ----------
    specs : list of FaultSpec
    n_slots : int
    seed : int
        Seeds the share draw, the rate events and the burst noise (with each truck's id).

    Attributes
    ----------
    depart_s_ : ndarray (N,)
        Time of each truck's first frame (NaN until then).
    sample_ : ndarray of uint64 (N,)
        Frames seen per truck.
    selected_ : ndarray of bool (n_specs, N)
        Truck in slot is subject to spec.
    remaining_s_ : ndarray (n_specs, N)
        Time left of a running rate event.
    held_ : ndarray (n_specs, N)
        Value a ``stuck`` fault holds.
    """

    def __init__(self, specs: list[FaultSpec], n_slots: int, seed: int = 0):
        labels = [s.label for s in specs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"fault names must be unique, got {labels}")
        self.specs = list(specs)
        self.n_slots = n_slots
        self.seed = seed
        n = len(self.specs)
        self.key_ = np.zeros(n_slots, dtype=np.uint64)
        self.depart_s_ = np.full(n_slots, np.nan)
        self.sample_ = np.zeros(n_slots, dtype=np.uint64)
        self.selected_ = np.zeros((n, n_slots), dtype=bool)
        self.remaining_s_ = np.zeros((n, n_slots))
        self.held_ = np.full((n, n_slots), np.nan)
        self._starts = [np.array(s.times_s) for s in self.specs]
        self._rated = np.array([i for i, s in enumerate(self.specs) if s.rate_per_h > 0], dtype=np.int64)
        self._rates_per_h = np.array([self.specs[i].rate_per_h for i in self._rated])
        self._rated_durations_s = np.array([self.specs[i].duration_s for i in self._rated])
        self._bursts = {i: column for column, i in enumerate(i for i, s in enumerate(self.specs) if s.kind == "burst")}

    def assign(self, slots: np.ndarray, truck_ids: list[str]) -> None:
        """New trucks in ``slots``: decide which specs hit them and reset their fault state."""
        slots = np.asarray(slots, dtype=np.int64)
        if len(truck_ids) != slots.size:
            raise ValueError(f"FaultInjector.assign: {len(truck_ids)} ids for {slots.size} slots")
        keys = truck_keys(self.seed, truck_ids)
        self.key_[slots] = keys
        self.depart_s_[slots] = np.nan
        self.sample_[slots] = 0
        self.remaining_s_[:, slots] = 0.0
        self.held_[:, slots] = np.nan
        for i, spec in enumerate(self.specs):
            if spec.truck_ids:
                self.selected_[i, slots] = [tid in spec.truck_ids for tid in truck_ids]
            else:
                draw = uniforms(keys, np.full(slots.size, i, dtype=np.uint64), _SHARE_CHANNEL)[:, 0]
                self.selected_[i, slots] = draw < spec.share

    def apply(self, t: float, frame: Frame) -> dict[str, np.ndarray]:
        """Inject the faults into ``frame`` in place.

        Returns
        -------
        dict of str -> ndarray of bool, shape (N,)
            Per spec label, which slots had that fault active this step (truth).
        """
        active = frame.active
        np.copyto(self.depart_s_, t, where=active & np.isnan(self.depart_s_))
        on = self._events_on(t, frame.dt_s, active)
        noise = None
        flags: dict[str, np.ndarray] = {}
        for i, spec in enumerate(self.specs):
            flags[spec.label] = on[i]
            values = getattr(frame, spec.signal)
            if spec.kind == "stuck":
                held = np.where(on[i], self.held_[i], values)
                np.copyto(self.held_[i], held, where=active)
                values[:] = held
            elif not on[i].any():
                continue
            elif spec.kind == "outlier":
                np.add(values, spec.magnitude, out=values, where=on[i])
            elif spec.kind == "burst":
                if noise is None:
                    channels = np.array([2000 + j for j in self._bursts], dtype=np.uint64)
                    noise = normals(self.key_, self.sample_, channels)
                np.add(values, spec.sigma * noise[:, self._bursts[i]], out=values, where=on[i])
            else:  # dropout
                values[on[i]] = np.nan
        self.sample_ += active.astype(np.uint64)
        return flags

    def apply_rows(self, dt: float, t_s: np.ndarray, slot: np.ndarray, sample: np.ndarray,
                   signals: dict[str, np.ndarray]) -> None:
        """Inject the faults into the signals of whole trips in place, as :meth:`apply` does step by step.

        Rows as :meth:`runner.truck.sensors.SensorSuite.read_rows` takes them: row i is sample
        ``sample[i]`` of the trip assigned to slot ``slot[i]``, each trip's rows contiguous and in sample
        order from 0, ``t_s`` their times.  A ``stuck`` fault holds the value of the trip's last sample
        before the event (NaN if none); rate events step their remaining time sample by sample.
        """
        n = sample.astype(np.int64)
        rows = np.arange(len(n))
        first = rows - n
        since = t_s - t_s[first]
        key = self.key_[slot]
        for i, spec in enumerate(self.specs):
            length = max(spec.duration_s, dt)
            if spec.rate_per_h > 0:
                on = self._rate_events_rows(i, spec.rate_per_h * dt / 3600.0, length, dt, key, slot, sample)
            else:
                on = _scheduled(since, self._starts[i], length)
            on &= self.selected_[i][slot]
            values = signals[spec.signal]
            if spec.kind == "stuck":
                last = np.maximum.accumulate(np.where(on, -1, rows))
                held = np.where(last >= first, values[np.maximum(last, 0)], np.nan)
                values[:] = np.where(on, held, values)
            elif spec.kind == "outlier":
                np.add(values, spec.magnitude, out=values, where=on)
            elif spec.kind == "burst":
                noise = normals(key, sample, np.array([2000 + i], dtype=np.uint64))[:, 0]
                np.add(values, spec.sigma * noise, out=values, where=on)
            else:  # dropout
                values[on] = np.nan

    def _rate_events_rows(self, i: int, chance: float, length: float, dt: float, key: np.ndarray,
                          slot: np.ndarray, sample: np.ndarray) -> np.ndarray:
        """Per row: a rate event of spec ``i`` runs (:func:`_rate_event_step`, sample by sample, every trip at once)."""
        draw = _rate_draws(key, sample, np.array([i]))[:, 0]
        remaining_s = np.zeros(self.n_slots)
        on = np.zeros(len(slot), dtype=bool)
        for _, rows in sample_groups(sample):
            at = slot[rows]
            on[rows], remaining_s[at] = _rate_event_step(remaining_s[at], draw[rows], chance, length, dt)
        return on

    def _events_on(self, t: float, dt: float, active: np.ndarray) -> np.ndarray:
        """(n_specs, N): which specs' events cover this sample, for the trucks on the road they select.

        The rate events of every spec take one step of :func:`_rate_event_step`
        (one uniform per spec and truck, :func:`_rate_draws`); their remaining
        time advances where the truck is active.
        """
        on = np.zeros((len(self.specs), self.n_slots), dtype=bool)
        rated = self._rated
        if rated.size:
            draw = _rate_draws(self.key_, self.sample_, rated).T
            chance = self._rates_per_h[:, None] * dt / 3600.0
            length = np.maximum(self._rated_durations_s, dt)[:, None]
            before = self.remaining_s_[rated]
            on[rated], after = _rate_event_step(before, draw, chance, length, dt)
            self.remaining_s_[rated] = np.where(active, after, before)
        since = t - self.depart_s_
        for i, spec in enumerate(self.specs):
            if spec.times_s:
                on[i] = _scheduled(since, self._starts[i], max(spec.duration_s, dt))
        on &= active & self.selected_
        return on
