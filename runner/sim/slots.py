"""Fixed-capacity slots for the trucks on the road.

Every per-truck array in the runner (plant state, sensor constants, estimator
state) has a leading fleet axis of ``capacity`` slots.  A truck that departs
takes the lowest free slot and keeps it until it arrives; a freed slot is
given to the next new truck, whose components are then reset, so no state
leaks from one truck to the next.  A truck with another trip to drive keeps
its slot while it is parked between trips (inactive, reserved for it), so
whatever its components learnt about the truck stays in that slot.  Nothing
here grows per step.
"""

from __future__ import annotations

import heapq

import numpy as np


class FleetFullError(RuntimeError):
    """More trucks are on the road at once than the slot capacity."""


class SlotTable:
    """Map SUMO vehicle ids to slots of a fixed-capacity fleet axis.

    Parameters
    ----------
    capacity : int
        Largest number of trucks on the road at the same time.

    Attributes
    ----------
    active : ndarray of bool, shape (capacity,)
        Slot holds a truck.
    active_slots : ndarray of int
        Indices of the occupied slots, ascending.
    active_ids : tuple of str
        Vehicle ids of the occupied slots, in the order of ``active_slots``;
        the order in which the runner reads SUMO each step.
    """

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"slot capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.active = np.zeros(capacity, dtype=bool)
        self._free = list(range(capacity))
        heapq.heapify(self._free)
        self._slot_of: dict[str, int] = {}
        self._parked: dict[str, int] = {}
        self._id_of: list[str | None] = [None] * capacity
        self.active_slots = np.zeros(0, dtype=np.intp)
        self.active_ids: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self._slot_of)

    def __contains__(self, vehicle_id: str) -> bool:
        return vehicle_id in self._slot_of

    def slot(self, vehicle_id: str) -> int:
        """The slot of an active vehicle."""
        return self._slot_of[vehicle_id]

    def vehicle_id(self, slot: int) -> str | None:
        """The vehicle in ``slot``, or None if it is free."""
        return self._id_of[slot]

    def admit(self, vehicle_ids: list[str] | tuple[str, ...], owners: list[str] | None = None) -> np.ndarray:
        """Give each new vehicle its owner's parked slot, or the lowest free slot; return the slots in order.

        ``owners`` (default: the vehicle ids) names the truck each vehicle is a trip of.

        Raises
        ------
        FleetFullError
            No slot is free; the message says which capacity to raise.
        """
        slots = np.empty(len(vehicle_ids), dtype=np.intp)
        for k, vid in enumerate(vehicle_ids):
            parked = self._parked.pop(vid if owners is None else owners[k], None)
            if parked is not None:
                self._occupy(vid, parked)
                slots[k] = parked
                continue
            if not self._free:
                raise FleetFullError(
                    f"more than {self.capacity} trucks on the road at once (arriving: {vid}); "
                    f"raise [run] capacity = {self.capacity} in the experiment (0 = one slot per truck)"
                )
            slot = heapq.heappop(self._free)
            self._occupy(vid, slot)
            slots[k] = slot
        self._refresh()
        return slots

    def parked(self, owner: str) -> bool:
        """Whether ``owner`` holds a parked slot (it arrived and has another trip to drive)."""
        return owner in self._parked

    def _occupy(self, vehicle_id: str, slot: int) -> None:
        self._slot_of[vehicle_id] = slot
        self._id_of[slot] = vehicle_id
        self.active[slot] = True

    def release(self, vehicle_ids: list[str] | tuple[str, ...], park: dict[str, str] | None = None) -> np.ndarray:
        """Free the slots of vehicles that left; unknown ids are ignored.

        A vehicle in ``park`` (vehicle id -> owner) keeps its slot reserved for
        the owner's next :meth:`admit` instead (inactive until then).
        """
        park = park or {}
        leaving = [(vid, self._slot_of.pop(vid)) for vid in vehicle_ids if vid in self._slot_of]
        if not leaving:
            return np.zeros(0, dtype=np.intp)
        for vid, slot in leaving:
            self._id_of[slot] = None
            self.active[slot] = False
            if vid in park:
                self._parked[park[vid]] = slot
            else:
                heapq.heappush(self._free, slot)
        self._refresh()
        return np.asarray([slot for _, slot in leaving], dtype=np.intp)

    def _refresh(self) -> None:
        self.active_slots = np.flatnonzero(self.active)
        self.active_ids = tuple(self._id_of[s] for s in self.active_slots)  # type: ignore[misc]


def only_active(active: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` where the slot is active, NaN in the empty slots (a fresh array)."""
    return np.where(active, values, np.nan)
