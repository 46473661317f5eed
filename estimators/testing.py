"""Conformance kit for estimator classes: ``check_estimator(MyEstimator)``.

Each check steps fresh estimators of the class on a synthetic fleet log with
known truth (:func:`estimators.synthetic.coupled_log`: 4 trucks, 30 s at
10 Hz; a class that needs a mass gets the true one) and holds them to the
contract of :mod:`estimators.base`:

=========================  ===================================================
``outputs``                the class is an estimator (:func:`estimators.plugins.checked_class`);
                           ``step`` returns exactly the declared outputs as
                           fresh (N,) arrays, bool for flags and float64 for
                           the rest, within the ranges of their units (:data:`OUTPUT_RANGES`)
``nan_inputs``             a slot whose every signal is NaN keeps its
                           estimates and is not flagged updated/gated/reset;
                           one NaN signal does not make a finite estimate NaN
``inactive_slots``         an inactive slot keeps its estimates, is not
                           flagged, and goes on as if those steps had not been
``reset_isolates_slots``   ``reset`` leaves the other slots as they were and
                           gives the reset slot the state of a fresh estimator
``batched_equals_per_slot``  N slots stepped together equal N one-slot runs
                           (flags exactly, floats to rounding: :data:`ROUNDING_RTOL`)
``pickle_round_trip``      a pickled copy continues bit-identically
``frame_not_mutated``      ``step`` changes neither the frame, the vehicle nor the mass
``deterministic``          two estimators given the same input give the same output
``hyperparameters``        scikit-learn style: every ``__init__`` argument is
                           stored under its name, none ends in ``_`` (learned
                           state), ``cls(**get_params())`` has the same params
=========================  ===================================================

"Equal" means bit for bit (NaN equal to NaN).  :func:`check_estimator`
raises :class:`EstimatorCheckError` naming the first failing check and why.
"""

from __future__ import annotations

import copy
import pickle
from dataclasses import dataclass, fields
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from estimators.base import FLAG_OUTPUTS, Estimator
from estimators.frame import SIGNALS, Frame, VehicleParams
from estimators.plugins import PluginError, checked_class
from estimators.synthetic import SyntheticLog, coupled_log

#: Plausible range of each float output in its unit: (low, high, unit).
OUTPUT_RANGES: dict[str, tuple[float, float, str]] = {
    "mass_kg": (100.0, 1e6, "kg"),
    "mass_var_kg2": (0.0, np.inf, "kg²"),
    "slope_rad": (-np.pi / 2, np.pi / 2, "rad"),
    "slope_var_rad2": (0.0, np.inf, "rad²"),
    "p_kinematic": (0.0, 1.0, "probability"),
    "p_dynamic": (0.0, 1.0, "probability"),
    "offset_mps2": (-10.0, 10.0, "m/s²"),
    "offset_var_m2ps4": (0.0, np.inf, "(m/s²)²"),
}
#: Steps before a check's probe, so that the state has moved away from its start.
WARMUP_STEPS = 150
#: The slot a check probes.
PROBE_SLOT = 1
#: Rounding allowed between a batch and one-slot runs (batched linear algebra may round differently).
ROUNDING_RTOL = 1e-9
ROUNDING_ATOL = 1e-12


class EstimatorCheckError(AssertionError):
    """An estimator class failed a check; ``check`` names it, the message says why."""

    def __init__(self, check: str, cls: type, reason: str):
        self.check = check
        super().__init__(f"check_estimator({cls.__name__}): check {check!r} failed: {reason}")


class _Failed(Exception):
    """A check's reason for failing (wrapped into EstimatorCheckError)."""


@dataclass
class _Subject:
    """The class under test, its hyperparameters and the log it is stepped on."""

    cls: type[Estimator]
    params: Mapping[str, object]
    log: SyntheticLog

    @property
    def n_slots(self) -> int:
        return self.log.vehicle.n_slots

    def frames(self) -> list[Frame]:
        """Copies of every frame of the log (a check may change them)."""
        everything = np.arange(self.n_slots)
        return [frame.take(everything) for frame in self.log.frames()]

    def fresh(self, vehicle: VehicleParams | None = None) -> Estimator:
        return self.cls(**self.params).bind(self.log.vehicle if vehicle is None else vehicle)

    def step(self, est: Estimator, frame: Frame, mass_kg: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """One step, with the true mass (or ``mass_kg``) when the class needs one; the outputs copied."""
        mass = (self.log.vehicle.mass_true_kg if mass_kg is None else mass_kg) if self.cls.needs_mass else None
        return {name: np.array(values, copy=True) for name, values in est.step(frame, mass).items()}

    def run(self, est: Estimator, frames: Sequence[Frame]) -> list[dict[str, np.ndarray]]:
        return [self.step(est, frame) for frame in frames]


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal flags, floats equal to rounding: |a − b| ≤ ROUNDING_RTOL·|b| + ROUNDING_ATOL (NaN equal to NaN)."""
    if a.dtype == bool or b.dtype == bool:
        return _equal(a, b)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=ROUNDING_RTOL, atol=ROUNDING_ATOL, equal_nan=True))


def _require_same(runs: Sequence[Sequence[dict]], slots: np.ndarray | slice, what: str,
                  same: Callable[[np.ndarray, np.ndarray], bool] = _equal) -> None:
    """_Failed unless the runs' outputs agree (``same``) at ``slots`` in every step."""
    first, second = runs
    for k, (a, b) in enumerate(zip(first, second)):
        for name in a:
            if not same(a[name][slots], b[name][slots]):
                raise _Failed(f"{what}: output {name} differs {k} step(s) later "
                              f"({a[name][slots]} against {b[name][slots]})")


def _require_kept(out: dict, before: dict, slot: int, what: str) -> None:
    """_Failed unless ``out`` reports the estimates of ``before`` at ``slot`` and no flag is set."""
    for name, values in out.items():
        if name in FLAG_OUTPUTS:
            if values[slot]:
                raise _Failed(f"{what}: {name} is True at slot {slot}; expected False (no update)")
        elif not _equal(values[slot:slot + 1], before[name][slot:slot + 1]):
            raise _Failed(f"{what}: {name} changed from {float(before[name][slot])!r} to {float(values[slot])!r} "
                          f"at slot {slot}; such a slot keeps its state")


def check_outputs(subject: _Subject) -> None:
    """The declared outputs: names, fresh (N,) arrays of the right dtype, values within their units."""
    try:
        checked_class(subject.cls.__name__, subject.cls)
    except PluginError as err:
        raise _Failed(str(err)) from None
    est, declared = subject.fresh(), set(subject.cls.outputs)
    raw_before: dict[str, np.ndarray] = {}
    copies: dict[str, np.ndarray] = {}
    seen: dict[str, list[np.ndarray]] = {name: [] for name in declared}
    mass = subject.log.vehicle.mass_true_kg if subject.cls.needs_mass else None
    for k, frame in enumerate(subject.frames()[:WARMUP_STEPS]):
        out = est.step(frame, mass)
        if set(out) != declared:
            raise _Failed(f"step returned {sorted(out)}; the class declares outputs {sorted(declared)}")
        for name, values in out.items():
            dtype = np.dtype(bool) if name in FLAG_OUTPUTS else np.dtype(np.float64)
            if not isinstance(values, np.ndarray) or values.shape != (subject.n_slots,) or values.dtype != dtype:
                raise _Failed(f"output {name} is {type(values).__name__} {getattr(values, 'dtype', '')} of shape "
                              f"{getattr(values, 'shape', None)}; expected {dtype} of shape ({subject.n_slots},)")
            if name in raw_before and not _equal(raw_before[name], copies[name]):
                raise _Failed(f"output {name} returned at step {k - 1} changed at step {k}: return a copy of the state")
            seen[name].append(values.copy())
        raw_before, copies = out, {name: values.copy() for name, values in out.items()}
    for name in sorted(declared - set(FLAG_OUTPUTS)):
        values = np.concatenate(seen[name])
        finite = values[np.isfinite(values)]
        if finite.size == 0:
            raise _Failed(f"output {name} is never finite in {WARMUP_STEPS} steps of a plain drive")
        low, high, unit = OUTPUT_RANGES[name]
        if finite.min() < low or finite.max() > high:
            raise _Failed(f"output {name} takes values from {finite.min():.6g} to {finite.max():.6g}, outside "
                          f"[{low:.6g}, {high:.6g}] {unit}: is it in {unit}?")


def check_nan_inputs(subject: _Subject) -> None:
    """A slot with every signal NaN keeps its state, unflagged; one NaN signal does not poison an estimate."""
    frames, slot = subject.frames(), PROBE_SLOT
    est = subject.fresh()
    before = subject.run(est, frames[:WARMUP_STEPS])[-1]
    for name in (*SIGNALS, "mass_kg") if subject.cls.needs_mass else SIGNALS:
        single = copy.deepcopy(est)
        frame = frames[WARMUP_STEPS].take(np.arange(subject.n_slots))
        mass = subject.log.vehicle.mass_true_kg.copy()
        (mass if name == "mass_kg" else getattr(frame, name))[slot] = np.nan
        after = [subject.step(single, frame, mass), *subject.run(single, frames[WARMUP_STEPS + 1:WARMUP_STEPS + 20])]
        for k, out in enumerate(after):
            poisoned = [output for output, values in before.items() if output not in FLAG_OUTPUTS
                        and np.isfinite(values[slot]) and not np.isfinite(out[output][slot])]
            if poisoned:
                raise _Failed(f"one NaN {name} at slot {slot} made {', '.join(poisoned)} NaN there {k} step(s) "
                              "later: a NaN input must not enter the state")
    frame = frames[WARMUP_STEPS]
    for name in SIGNALS:
        getattr(frame, name)[slot] = np.nan
    _require_kept(subject.step(est, frame), before, slot, "every signal NaN")


def check_inactive_slots(subject: _Subject) -> None:
    """An inactive slot keeps its state, unflagged, and continues as if the inactive steps had not been."""
    frames, slot, idle = subject.frames(), PROBE_SLOT, 10
    est = subject.fresh()
    before = subject.run(est, frames[:WARMUP_STEPS])[-1]
    twin = copy.deepcopy(est)
    for frame in frames[WARMUP_STEPS:WARMUP_STEPS + idle]:
        frame.active[slot] = False
        _require_kept(subject.step(est, frame), before, slot, "inactive slot")
    later = frames[WARMUP_STEPS + idle:WARMUP_STEPS + idle + 30]
    _require_same([subject.run(est, later), subject.run(twin, later)], slice(slot, slot + 1),
                  f"slot {slot} after {idle} inactive steps, against a copy that skipped them")


def check_reset_isolates_slots(subject: _Subject) -> None:
    """``reset`` leaves the other slots untouched and gives the reset slot a fresh estimator's state."""
    frames, slot = subject.frames(), PROBE_SLOT
    est = subject.fresh()
    subject.run(est, frames[:WARMUP_STEPS])
    twin = copy.deepcopy(est)
    est.reset(np.array([slot]))
    later = frames[WARMUP_STEPS:WARMUP_STEPS + 50]
    reset_run = subject.run(est, later)
    others = np.array([s for s in range(subject.n_slots) if s != slot])
    _require_same([reset_run, subject.run(twin, later)], others, f"the other slots after reset([{slot}])")
    _require_same([reset_run, subject.run(subject.fresh(), later)], slice(slot, slot + 1),
                  f"slot {slot} after reset([{slot}]), against a fresh estimator")


def check_batched_equals_per_slot(subject: _Subject) -> None:
    """N slots stepped together give what N estimators of one slot each give."""
    frames = subject.frames()[:WARMUP_STEPS]
    batched = subject.run(subject.fresh(), frames)
    vehicle = subject.log.vehicle
    for slot in range(subject.n_slots):
        index = np.array([slot])
        alone = VehicleParams(**{f.name: getattr(vehicle, f.name)[index] for f in fields(VehicleParams)})
        est = subject.fresh(alone)
        single = [subject.step(est, frame.take(index), vehicle.mass_true_kg[index]) for frame in frames]
        _require_same([[{k: v[index] for k, v in out.items()} for out in batched], single], slice(None),
                      f"slot {slot} of the batch against a one-slot estimator", _close)


def check_pickle_round_trip(subject: _Subject) -> None:
    """A pickled copy taken mid-run continues bit-identically."""
    frames = subject.frames()
    est = subject.fresh()
    subject.run(est, frames[:WARMUP_STEPS])
    twin = pickle.loads(pickle.dumps(est))
    later = frames[WARMUP_STEPS:WARMUP_STEPS + 50]
    _require_same([subject.run(est, later), subject.run(twin, later)], slice(None), "the unpickled copy")


def check_frame_not_mutated(subject: _Subject) -> None:
    """``step`` leaves the frame, the vehicle constants and the mass input as they were."""
    frames, slot = subject.frames(), PROBE_SLOT
    for k, frame in enumerate(frames):
        if k % 25 == 0:
            frame.active[slot] = False
            frame.wheel_speed_mps[(slot + 1) % subject.n_slots] = np.nan
    vehicle = copy.deepcopy(subject.log.vehicle)
    est = subject.fresh()
    for k, frame in enumerate(frames[:WARMUP_STEPS]):
        kept = copy.deepcopy(frame)
        subject.step(est, frame)
        changed = [f.name for f in fields(Frame) if not _equal(np.asarray(getattr(frame, f.name)),
                                                                 np.asarray(getattr(kept, f.name)))]
        if changed:
            raise _Failed(f"step {k} changed the frame's {', '.join(changed)}")
    changed = [f.name for f in fields(VehicleParams) if not _equal(getattr(vehicle, f.name),
                                                                     getattr(subject.log.vehicle, f.name))]
    if changed:
        raise _Failed(f"stepping changed the vehicle's {', '.join(changed)}")


def check_deterministic(subject: _Subject) -> None:
    """Two estimators of the same hyperparameters, bound and reset alike, give the same outputs."""
    frames = subject.frames()[:WARMUP_STEPS]
    runs = []
    for _ in range(2):
        est = subject.fresh()
        first = subject.run(est, frames[:WARMUP_STEPS // 2])
        est.reset(np.array([PROBE_SLOT]))
        runs.append(first + subject.run(est, frames[WARMUP_STEPS // 2:]))
    _require_same(runs, slice(None), "a second estimator on the same frames")


def check_hyperparameters(subject: _Subject) -> None:
    """Arguments stored under their names, none named like learned state, ``get_params`` round-trips."""
    est = subject.cls(**subject.params)
    names = subject.cls.hyperparameter_names()
    missing = [name for name in names if not hasattr(est, name)]
    if missing:
        raise _Failed(f"__init__ argument(s) {', '.join(missing)} not stored as attributes of the same name")
    if any(name.endswith("_") for name in names):
        raise _Failed(f"hyperparameter name(s) {[n for n in names if n.endswith('_')]} end in '_', "
                      "which marks learned state")
    params = est.get_params()
    again = subject.cls(**params).get_params()
    if repr(again) != repr(params):
        raise _Failed(f"cls(**get_params()).get_params() = {again!r}, not {params!r}")


#: Every check by name, in the order :func:`check_estimator` runs them.
CHECKS: dict[str, Callable[[_Subject], None]] = {
    "outputs": check_outputs,
    "nan_inputs": check_nan_inputs,
    "inactive_slots": check_inactive_slots,
    "reset_isolates_slots": check_reset_isolates_slots,
    "batched_equals_per_slot": check_batched_equals_per_slot,
    "pickle_round_trip": check_pickle_round_trip,
    "frame_not_mutated": check_frame_not_mutated,
    "deterministic": check_deterministic,
    "hyperparameters": check_hyperparameters,
}


def check_estimator(cls: type, params: Mapping[str, object] | None = None,
                    checks: Sequence[str] | None = None) -> list[str]:
    """Run the conformance checks on an estimator class.

    Parameters
    ----------
    cls : type
        The estimator class (a subclass of :class:`estimators.base.Estimator`).
    params : mapping, optional
        Hyperparameters to construct it with (default: its ``__init__`` defaults).
    checks : sequence of str, optional
        Names of :data:`CHECKS` to run (default: all, in order).

    Returns
    -------
    list of str
        The checks run (all passed).

    Raises
    ------
    EstimatorCheckError
        The first failing check: its name and why (an exception the estimator
        raised during a check counts as a failure of that check).
    """
    names = list(CHECKS) if checks is None else list(checks)
    unknown = [name for name in names if name not in CHECKS]
    if unknown:
        raise ValueError(f"unknown check(s) {unknown}; checks: {', '.join(CHECKS)}")
    subject = _Subject(cls, dict(params or {}), coupled_log(n=4, duration_s=30.0, seed=7))
    for name in names:
        try:
            CHECKS[name](subject)
        except _Failed as failure:
            raise EstimatorCheckError(name, cls, str(failure)) from None
        except Exception as err:
            raise EstimatorCheckError(name, cls, f"raised {type(err).__name__}: {err}") from err
    return names
