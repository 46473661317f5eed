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
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from analysis.rundir import estimate_column
from estimators.bank import EstimatorBank, VariantSpec
from estimators.base import FLAG_OUTPUTS
from estimators.frame import FLAGS, OPTIONAL_SIGNALS, SIGNALS, Frame, VehicleParams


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
                 trucks: Mapping[int, str] | None = None):
        self.vehicles = vehicles
        self.trucks = trucks or {}
        self.vehicle = VehicleParams.empty(capacity)
        self.bank = EstimatorBank(variants).bind(self.vehicle)
        self._column_of = {variant: {output: estimate_column(variant, output) for output in est.outputs}
                           for variant, est in self.bank.estimators_.items()}
        self.columns = {
            column: np.dtype(bool) if output in FLAG_OUTPUTS else np.dtype(np.float64)
            for outputs in self._column_of.values() for output, column in outputs.items()
        }
        self._owner = np.full(capacity, -1, dtype=np.int64)

    def _same_truck(self, slot: int, code: int) -> bool:
        """Whether trip ``code`` in ``slot`` continues the truck of the slot's previous trip."""
        previous = int(self._owner[slot])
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
        n_slots = self.vehicle.n_slots
        dt = np.broadcast_to(np.asarray(dt_s, dtype=float), t_s.shape)
        starts = np.flatnonzero(np.r_[True, t_s[1:] != t_s[:-1]])
        ends = np.r_[starts[1:], len(t_s)]
        out = {name: np.empty(len(t_s), dtype=dtype) for name, dtype in self.columns.items()}
        for start, end in zip(starts, ends):
            at, codes = slot[start:end], truck[start:end]
            new = self._owner[at] != codes
            if new.any():
                next_trip = np.array([self._same_truck(s, code) for s, code in zip(at[new], codes[new])], dtype=bool)
                for s, code in zip(at[new], codes[new]):
                    self.vehicle.assign(np.array([s]), **self.vehicles[code])
                self._owner[at[new]] = codes[new]
                self.bank.reset(at[new][~next_trip])
                self.bank.start_trip(at[new][next_trip])
            frame = Frame.empty(n_slots, float(dt[start]))  # fresh arrays each step, as the runner's sensors give
            frame.t_s = float(t_s[start])
            frame.active[at] = True
            for name in SIGNALS + FLAGS:
                if name in signals or name not in OPTIONAL_SIGNALS:
                    getattr(frame, name)[at] = signals[name][start:end]
            for variant, outputs in self.bank.step(frame).items():
                for output, values in outputs.items():
                    out[self._column_of[variant][output]][start:end] = values[at]
        return out
