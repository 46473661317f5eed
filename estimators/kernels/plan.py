"""Variant stacking: a bank's variants grouped by kernel family, one kernel call per family and step.

A :class:`KernelPlan` splits a bound :class:`~estimators.bank.EstimatorBank`
into groups, one per kernel family (:mod:`estimators.kernels.families`), and
the estimators without a kernel (plugins), which run their numpy ``step``.
The mass groups run first, then the slope groups with the mass rows of their
variants' mass sources, so the cost of a step grows with the number of
families, not of variants.  :func:`step_bank` is the bank's per-step hook,
:func:`step_rows` the whole-series path of replay and ``massgrade estimate``
(every variant must have a kernel), :func:`step_alone` the hook of an
estimator stepped on its own.  Plans live beside the bank (a weak
dictionary), never in its pickle; a group re-packs its estimators' state
whenever it finds that state is no longer its own memory (a new ``bind``,
an unpickled copy).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from weakref import WeakKeyDictionary

import numpy as np

from estimators.bank import TRUE_MASS
from estimators.base import Estimator
from estimators.features import FrameFeatures
from estimators.frame import Frame
from estimators.kernels.families import FAMILY_OF, Family, Field
from estimators.kernels.inputs import RowInputs

#: How a caller steps the variants without a kernel of one phase: [(variant name, estimator, its mass rows
#: or None)] -> {variant name: {output: rows}}.
NumpySteps = Callable[[Sequence[tuple[str, Estimator, np.ndarray | None]]], dict[str, dict[str, np.ndarray]]]

_PLANS: WeakKeyDictionary = WeakKeyDictionary()
_ALONE: WeakKeyDictionary = WeakKeyDictionary()


def _pack(estimators: Sequence[Estimator], fields: Sequence[Field], dtype: type) -> np.ndarray | None:
    """One (V, F, S) array holding ``fields`` of every estimator; the attributes become views of it."""
    if not fields:
        return None
    n_slots = fields[0].get(estimators[0]).shape[-1]
    packed = np.empty((len(estimators), sum(f.rows for f in fields), n_slots), dtype=dtype)
    for j, est in enumerate(estimators):
        start = 0
        for f in fields:
            view = packed[j, start:start + f.rows].reshape((*f.shape, n_slots))
            view[...] = f.get(est)
            f.set(est, view)
            start += f.rows
    return packed


class Group:
    """The variants of one kernel family, their packed state and their parameter rows.

    Parameters
    ----------
    family : Family
    names : sequence of str
        Variant names, in the order of ``estimators``.
    estimators : sequence of Estimator
        Bound estimators of the family's classes.
    """

    def __init__(self, family: Family, names: Sequence[str], estimators: Sequence[Estimator]):
        self.family = family
        self.names = tuple(names)
        self.estimators = tuple(estimators)
        self.params = np.array([family.params(est) for est in estimators], dtype=np.float64)
        self._floats: np.ndarray | None = None
        self._flags: np.ndarray | None = None

    def _is_packed(self) -> bool:
        """The estimators' state is still this group's memory.

        Checked on the first field only: ``bind`` (the one way to reallocate state) replaces every
        field, and so does packing by another group.
        """
        first = self.family.floats[0]
        return self._floats is not None and all(first.get(est).base is self._floats for est in self.estimators)

    def run(self, inputs: RowInputs, mass: np.ndarray | None) -> list[dict[str, np.ndarray]]:
        """Step every variant on ``inputs``; each variant's outputs in its ``outputs`` order."""
        if not self._is_packed():
            self._floats = _pack(self.estimators, self.family.floats, np.float64)
            self._flags = _pack(self.estimators, self.family.flags, np.bool_)
        out = self.family.run(self._floats, self._flags, self.params, inputs, mass)
        return [{name: out[name][j] for name in est.outputs} for j, est in enumerate(self.estimators)]

    def masses(self, sources: Mapping[str, str], results: Mapping[str, dict], inputs: RowInputs) -> np.ndarray:
        """(V, R) mass rows: each variant's mass source's estimate, the true mass, or NaN (no mass needed)."""
        mass = np.full((len(self.estimators), inputs.n_rows), np.nan)
        for j, (name, est) in enumerate(zip(self.names, self.estimators)):
            if est.needs_mass:
                mass[j] = mass_rows(sources[name], results, inputs)
        return mass


def mass_rows(source: str, results: Mapping[str, dict], inputs: RowInputs) -> np.ndarray:
    """The rows' mass from ``source``: the true mass (``"true"``) or that variant's ``mass_kg`` rows, kg."""
    return inputs.mass_true_kg if source == TRUE_MASS else results[source]["mass_kg"]


class KernelPlan:
    """A bound bank's variants as kernel groups (by family) and numpy estimators, mass first.

    Parameters
    ----------
    estimators : mapping of str to Estimator
        The bank's ``estimators_`` (mass variants first).
    mass_sources : mapping of str to str
        Each variant's ``mass_source``.
    """

    def __init__(self, estimators: Mapping[str, Estimator], mass_sources: Mapping[str, str]):
        self.estimators = estimators
        self.mass_sources = dict(mass_sources)
        phases: tuple[dict, dict] = ({}, {})
        self.numpy_steps: list[tuple[str, Estimator]] = []
        for name, est in estimators.items():
            family = FAMILY_OF.get(type(est))
            if family is None or not family.steps(est):
                self.numpy_steps.append((name, est))
            else:
                phases[family.needs_mass].setdefault(family, []).append((name, est))
        self.mass_groups, self.slope_groups = (
            [Group(family, *zip(*members)) for family, members in phase.items()] for phase in phases)
        self.numpy_mass = [(n, e) for n, e in self.numpy_steps if e.quantity != "slope"]
        self.numpy_slope = [(n, e) for n, e in self.numpy_steps if e.quantity == "slope"]

    @property
    def all_compiled(self) -> bool:
        """Every variant has a kernel."""
        return not self.numpy_steps

    def run(self, inputs: RowInputs, step_numpy: NumpySteps) -> dict[str, dict[str, np.ndarray]]:
        """Every variant's outputs on ``inputs``, in the bank's order; ``step_numpy`` steps those without a kernel.

        Phase by phase (mass, then slope), the kernel groups first, then the numpy variants, each with
        the mass rows of its mass source (None where it needs no mass).
        """
        results: dict[str, dict[str, np.ndarray]] = {}
        for groups, numpy_steps in ((self.mass_groups, self.numpy_mass), (self.slope_groups, self.numpy_slope)):
            for group in groups:
                mass = group.masses(self.mass_sources, results, inputs) if group.family.needs_mass else None
                results.update(zip(group.names, group.run(inputs, mass)))
            if numpy_steps:
                results.update(step_numpy(
                    [(name, est, mass_rows(self.mass_sources[name], results, inputs) if est.needs_mass else None)
                     for name, est in numpy_steps]))
        return {name: results[name] for name in self.estimators}


def _plan(bank) -> KernelPlan:
    plan = _PLANS.get(bank)
    if plan is None or plan.estimators is not bank.estimators_:
        plan = _PLANS[bank] = KernelPlan(bank.estimators_, {v.name: v.mass_source for v in bank.variants})
    return plan


def step_bank(bank, frame: Frame, features: FrameFeatures) -> dict[str, dict[str, np.ndarray]]:
    """One live step of a bound bank through its plan (kernels, and numpy for the variants without one)."""
    def step_numpy(steps):
        return {name: est.step(frame, mass, features) for name, est, mass in steps}

    return _plan(bank).run(RowInputs.of_step(features), step_numpy)


def step_rows(bank, inputs: RowInputs, step_numpy: NumpySteps) -> dict[str, dict[str, np.ndarray]]:
    """Every variant of a bound bank over rows (a whole series: the time loop is in the kernels), those
    without a kernel stepped by ``step_numpy`` over the same rows."""
    return _plan(bank).run(inputs, step_numpy)


def step_alone(est: Estimator, frame: Frame, mass_kg: np.ndarray | None,
               features: FrameFeatures | None) -> dict[str, np.ndarray] | None:
    """The kernel step of an estimator stepped on its own; None when its class has no kernel."""
    family = FAMILY_OF.get(type(est))
    if family is None or not family.steps(est):
        return None
    group = _ALONE.get(est)
    if group is None:
        group = _ALONE[est] = Group(family, ("alone",), (est,))
    features = FrameFeatures(frame, est.vehicle_) if features is None else features
    inputs = RowInputs.of_step(features)
    mass = None
    if family.needs_mass:
        mass = np.full((1, inputs.n_rows), np.nan)
        if est.needs_mass:
            mass[0] = mass_kg
    return group.run(inputs, mass)[0]
