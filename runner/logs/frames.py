"""An estimator bank stepped over logged rows of sensor frames, without SUMO.

Two things run the estimators on logged data: replaying a recorded run with
the same or new variants (:mod:`runner.execute.replay`) and a user's log of one real
vehicle (:mod:`runner.logs.user_log`).  Both hand :class:`FrameStepper` rows —
one per truck and time step, grouped by time in time order — in the
vocabulary of :mod:`estimators.frame` (``SIGNALS`` and ``FLAGS``), together
with each row's slot of the fleet axis.  Every distinct time is one
:class:`~estimators.frame.Frame`, built exactly as the runner builds it:
fresh arrays of the whole axis, NaN and inactive wherever no row is.  A slot
whose truck changes (a truck entering it) gets that truck's constants and
fresh estimator state, as the runner's admission does.  The bank's state
carries from one call to the next, so a long log can be fed chunk by chunk.

Fed a recorded run's rows with their recorded slots, each estimator sees the
arrays it saw in the run and gives bit-identical estimates.

On the compiled path (:mod:`estimators.kernels`) the rows between two
admissions (steps where a truck enters a slot) go to the kernels in one
call per family, the time loop inside the kernel, with the frame features
computed by numpy over all those rows at once; the variants without a
kernel (a user's plugin) are stepped frame by frame over the same rows, in
the bank's order (mass variants, then slope variants, each phase after the
kernels of its own), so a compiled slope filter can read a plugin's mass
and a plugin a compiled one's.  A plugin that needs a mass sees its
source's estimate in the slots of the frame's rows and NaN in the others
(inactive slots, which no estimator updates).  Each row still steps its
slot exactly as the frame would, so the estimates are the same bits.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence, Set
from functools import partial

import numpy as np

from analysis.rundir import estimate_column
from estimators.bank import EstimatorBank, VariantSpec
from estimators.base import FLAG_OUTPUTS, Estimator
from estimators.features import FrameFeatures, remember_wheel_speed
from estimators.frame import FLAGS, OPTIONAL_SIGNALS, SIGNALS, VEHICLE_FIELDS, Frame, VehicleParams
from estimators.kernels import compiled
from estimators.kernels.inputs import RowInputs, kernel_array
from estimators.kernels.plan import step_rows


class LogError(ValueError):
    """A log, a vehicle file or a run to replay is invalid; the message names file, column or key, and value."""


class FrameStepper:
    """An :class:`EstimatorBank` over ``capacity`` slots, stepped on rows of frame signals.

    Parameters
    ----------
    variants : sequence of VariantSpec
        The estimator variants (validated by the bank).
    vehicles : mapping
        ``trip -> {vehicle field: value}`` (:data:`estimators.frame.VEHICLE_FIELDS`),
        for every trip code the rows will name.
    capacity : int
        Slots of the fleet axis.
    trucks : mapping, optional
        ``trip -> truck``: a trip that follows one of the same truck in its slot
        starts a trip (:meth:`EstimatorBank.start_trip`) instead of a reset.
    signals : set of str, optional
        The frame signals the rows' sensors measure (the bank's ``signals``: the
        estimates they do not support are NaN); default all.

    Attributes
    ----------
    bank : EstimatorBank
        Bound to :attr:`vehicle`.
    vehicle : VehicleParams
    columns : dict of str to numpy dtype
        ``<variant>.<output>`` of every estimator output, in the bank's order
        (the order a live run records them in).
    """

    def __init__(self, variants: Sequence[VariantSpec], vehicles: Mapping[int, Mapping[str, float]], capacity: int,
                 trucks: Mapping[int, str] | None = None, signals: Set[str] | None = None):
        self.vehicles = vehicles
        self.trucks = trucks or {}
        self.vehicle = VehicleParams.empty(capacity)
        self.bank = EstimatorBank(variants, signals).bind(self.vehicle)
        self._column_of = {variant: {output: estimate_column(variant, output) for output in est.outputs}
                           for variant, est in self.bank.estimators_.items()}
        self.columns = {
            column: np.dtype(bool) if output in FLAG_OUTPUTS else np.dtype(np.float64)
            for outputs in self._column_of.values() for output, column in outputs.items()
        }
        self._owner = np.full(capacity, -1, dtype=np.int64)
        self._codes = np.array(sorted(vehicles), dtype=np.int64)
        self._constants = {name: np.array([vehicles[code].get(name, np.nan) for code in self._codes], dtype=float)
                           for name in VEHICLE_FIELDS}

    def _same_truck(self, previous: int, code: int) -> bool:
        """Whether trip ``code`` continues the truck of trip ``previous`` in its slot (-1: the slot was empty)."""
        return previous >= 0 and self.trucks.get(previous, previous) == self.trucks.get(code, code)

    def step_rows(
        self,
        t_s: np.ndarray,
        dt_s: float | np.ndarray,
        slot: np.ndarray,
        truck: np.ndarray,
        signals: Mapping[str, np.ndarray],
    ) -> dict[str, np.ndarray]:
        """Step the bank once per distinct time of the rows; every estimate of every row.

        Parameters
        ----------
        t_s : ndarray (R,)
            Time of each row; rows of one step are contiguous, steps in time order.
        dt_s : float or ndarray (R,)
            The frames' sampling time: one for all, or per row (a step takes its first row's).
        slot : ndarray of int (R,)
            Slot of each row (distinct within a step).
        truck : ndarray of int (R,)
            Truck code of each row, a key of ``vehicles``.
        signals : mapping
            One (R,) array per name of :data:`~estimators.frame.SIGNALS` (float, NaN = missing)
            and :data:`~estimators.frame.FLAGS` (bool); an absent optional signal
            (:data:`~estimators.frame.OPTIONAL_SIGNALS`) is missing throughout.

        Returns
        -------
        dict of str to ndarray (R,)
            One array per :attr:`columns` entry.
        """
        dt = np.broadcast_to(np.asarray(dt_s, dtype=float), t_s.shape)
        starts = np.flatnonzero(np.r_[True, t_s[1:] != t_s[:-1]])
        ends = np.r_[starts[1:], len(t_s)]
        out = {name: np.empty(len(t_s), dtype=dtype) for name, dtype in self.columns.items()}
        if compiled():
            self._step_series(starts, t_s, dt, np.asarray(slot, dtype=np.int64), np.asarray(truck, dtype=np.int64),
                              signals, out)
            for variant, outputs in self.bank.unsupported_.items():
                for output in outputs:
                    out[self._column_of[variant][output]][:] = np.nan
            return out
        for start, end in zip(starts, ends):
            at, codes = slot[start:end], truck[start:end]
            new = self._owner[at] != codes
            if new.any():
                previous = self._owner[at[new]]
                next_trip = np.array([self._same_truck(int(p), int(c)) for p, c in zip(previous, codes[new])],
                                     dtype=bool)
                for s, code in zip(at[new], codes[new]):
                    self.vehicle.assign(np.array([s]), **self.vehicles[code])
                self._owner[at[new]] = codes[new]
                self.bank.reset(at[new][~next_trip])
                self.bank.start_trip(at[new][next_trip])
            for variant, outputs in self.bank.step(self._frame(start, end, t_s, dt, at, signals)).items():
                for output, values in outputs.items():
                    out[self._column_of[variant][output]][start:end] = values[at]
        return out

    def _frame(self, start: int, end: int, t_s: np.ndarray, dt: np.ndarray, at: np.ndarray,
               signals: Mapping[str, np.ndarray]) -> Frame:
        """The frame of the step of rows ``start:end`` (slots ``at``): fresh arrays of the whole axis, as the
        runner's sensors give, NaN and inactive wherever no row is; Δt of its first row."""
        frame = Frame.empty(self.vehicle.n_slots, float(dt[start]))
        frame.t_s = float(t_s[start])
        frame.active[at] = True
        for name in SIGNALS + FLAGS:
            if name in signals or name not in OPTIONAL_SIGNALS:
                getattr(frame, name)[at] = signals[name][start:end]
        return frame

    def _admissions(self, slot: np.ndarray, truck: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows whose trip differs from the slot's previous one (a trip entering it), and of those the ones
        continuing the truck of that previous trip (:meth:`_same_truck`); updates the owners."""
        order = np.argsort(slot, kind="stable")
        by_slot, trips = slot[order], truck[order]
        first = np.r_[True, by_slot[1:] != by_slot[:-1]]
        previous = np.where(first, self._owner[by_slot], np.r_[-1, trips[:-1]])
        new, next_trip = np.empty(len(slot), dtype=bool), np.zeros(len(slot), dtype=bool)
        new[order] = previous != trips
        for row in np.flatnonzero(new[order]):
            next_trip[order[row]] = self._same_truck(int(previous[row]), int(trips[row]))
        last = np.r_[by_slot[1:] != by_slot[:-1], True]
        self._owner[by_slot[last]] = trips[last]
        return new, next_trip

    def _admit(self, slot: np.ndarray, truck: np.ndarray, admitted: np.ndarray, next_trip: np.ndarray) -> None:
        """The trips of rows ``admitted`` enter their slots: constants, then a reset or a trip start."""
        for row in admitted:
            self.vehicle.assign(slot[row:row + 1], **self.vehicles[truck[row]])
        self.bank.reset(slot[admitted[~next_trip[admitted]]])
        self.bank.start_trip(slot[admitted[next_trip[admitted]]])

    def _step_series(self, starts: np.ndarray, t_s: np.ndarray, dt: np.ndarray, slot: np.ndarray,
                     truck: np.ndarray, signals: Mapping[str, np.ndarray], out: dict[str, np.ndarray]) -> None:
        """The compiled path of :meth:`step_rows`: one kernel call per family for the rows between admissions,
        the variants without a kernel frame by frame over them (:meth:`_step_frames`)."""
        n_rows = len(slot)
        step_of_row = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, n_rows]))
        dt_rows = dt[starts][step_of_row]  # a step's frame takes its first row's Δt
        new, next_trip = self._admissions(slot, truck)
        bounds = np.unique(np.r_[0, starts[np.unique(step_of_row[new])], n_rows])
        constants = {name: values[np.searchsorted(self._codes, truck)] for name, values in self._constants.items()}
        for start, end in itertools.pairwise(bounds):
            self._admit(slot, truck, start + np.flatnonzero(new[start:end]), next_trip)
            rows = slice(start, end)
            frame = Frame(t_s=np.nan, dt_s=np.nan, active=np.ones(end - start, dtype=bool),
                          **{name: kernel_array(signals[name][rows], bool if name in FLAGS else np.float64)
                             for name in SIGNALS + FLAGS if name in signals or name not in OPTIONAL_SIGNALS})
            vehicle = VehicleParams(**{name: values[rows] for name, values in constants.items()})
            inputs = RowInputs(FrameFeatures(frame, vehicle), slot[rows], dt_rows[rows], vehicle.mass_true_kg,
                               t_s[rows])
            step_frames = partial(self._step_frames, steps=starts[(starts >= start) & (starts < end)], first=start,
                                  end=end, t_s=t_s, dt=dt, slot=slot, signals=signals)
            for variant, outputs in step_rows(self.bank, inputs, step_frames).items():
                for output, values in outputs.items():
                    out[self._column_of[variant][output]][rows] = values
            last = end - 1 - np.unique(slot[rows][::-1], return_index=True)[1]
            self.bank.previous_speed_[slot[last]] = frame.wheel_speed_mps[last - start]

    def _step_frames(self, variants: Sequence[tuple[str, Estimator, np.ndarray | None]], *, steps: np.ndarray,
                     first: int, end: int, t_s: np.ndarray, dt: np.ndarray, slot: np.ndarray,
                     signals: Mapping[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        """Variants without a kernel, (name, estimator, mass rows or None), stepped frame by frame over rows
        ``first:end`` (the steps starting at ``steps``, no admission among them but at the first);
        their outputs as rows.

        Each frame is :meth:`_frame`'s; the differentiated wheel speed starts from the bank's previous
        speed (a copy: each phase steps the same frames).
        """
        previous = self.bank.previous_speed_.copy()
        outputs = {name: {output: np.empty(end - first, dtype=self.columns[column])
                          for output, column in self._column_of[name].items()} for name, _, _ in variants}
        for start, stop in zip(steps, np.r_[steps[1:], end]):
            at = slot[start:stop]
            frame = self._frame(start, stop, t_s, dt, at, signals)
            features = FrameFeatures(frame, self.vehicle, previous)
            for name, est, mass in variants:
                frame_mass = None
                if mass is not None:
                    frame_mass = np.full(self.vehicle.n_slots, np.nan)
                    frame_mass[at] = mass[start - first:stop - first]
                for output, values in est.step(frame, frame_mass, features).items():
                    outputs[name][output][start - first:stop - first] = values[at]
            remember_wheel_speed(previous, frame)
        return outputs
