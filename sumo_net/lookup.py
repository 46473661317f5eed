"""Vectorised truth look-ups by SUMO edge and lane position (for the runner's hot loop).

:class:`TruthLookup` holds every route of a truth table (:mod:`sumo_net.truth`)
laid end to end on one axis, so that a whole fleet is looked up with one
``numpy.interp``:

* :meth:`TruthLookup.at` — the designed value (slope, grade, curvature,
  elevation, station) at each vehicle's front,
* :meth:`TruthLookup.sumo_slope_deg` — the slope SUMO itself reports: in
  SUMO 1.28 ``vehicle.getSlope`` is the slope of the chord from the
  vehicle's back to its front, atan(Δz / Δs_horizontal), not the slope under
  the front; on a vertical curve of 13 % over 80 m a 16.5 m truck sees up to
  0.8° less than the point slope.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

#: Truth columns a lookup interpolates.
_COLUMNS = ("s_m", "x_m", "y_m", "z_m", "grade_pct", "slope_deg", "curvature_1pm", "heading_deg")
#: Gap between routes on the common axis, m (larger than any vehicle).
_ROUTE_GAP_M = 1000.0


class TruthLookup:
    """Designed truth along every route, looked up by (route, edge, lane position).

    Parameters
    ----------
    truth : DataFrame
        A truth table (columns of :data:`sumo_net.truth.TRUTH_COLUMNS`).
    loop_routes : iterable of str
        Routes that trucks drive repeatedly (the back of a truck near the
        start of a lap lies at the end of the previous lap).

    Attributes
    ----------
    routes_ : list of str
        Route names, indexable by the route indices used in the methods.
    """

    def __init__(self, truth: pd.DataFrame, loop_routes=()):
        self.loop_routes = frozenset(loop_routes)
        self.routes_ = list(dict.fromkeys(truth["route"]))
        axis, keys, starts, lap = [], {}, [], []
        base = 0.0
        for route in self.routes_:
            group = truth[truth["route"] == route]
            edge_start = group.groupby("edge_id", sort=False)["edge_pos_m"].transform("min")
            # Arc length along the route (3D): edges join at zero-length junctions.
            lengths = group.groupby("edge_id", sort=False)["edge_pos_m"].agg(lambda p: p.max() - p.min())
            first = dict(zip(lengths.index, np.concatenate([[0.0], np.cumsum(lengths.to_numpy())[:-1]])))
            arc = group["edge_id"].map(first).to_numpy() + (group["edge_pos_m"] - edge_start).to_numpy()
            for edge_id, pos0 in zip(lengths.index, group.groupby("edge_id", sort=False)["edge_pos_m"].min()):
                keys[(route, edge_id)] = base + first[edge_id] - pos0
            axis.append(base + arc)
            starts.append(base)
            lap.append(lengths.sum())
            base += lengths.sum() + _ROUTE_GAP_M
        self._axis = np.concatenate(axis)  # increasing: routes in order, samples in driving order
        rows = pd.concat([truth[truth["route"] == route] for route in self.routes_])
        self._values = {c: rows[c].to_numpy(dtype=float) for c in _COLUMNS}
        self._edge_keys = keys
        self._route_start = np.array(starts)
        self._route_length = np.array(lap)
        self._is_loop = np.array([route in self.loop_routes for route in self.routes_])

    @classmethod
    def from_csv(cls, truth_csv: str | Path, loop_routes=()) -> TruthLookup:
        """Read a ``<name>.truth.csv``."""
        return cls(pd.read_csv(truth_csv), loop_routes)

    def route_index(self, routes) -> np.ndarray:
        """Indices of route names (into :attr:`routes_`)."""
        return np.array([self.routes_.index(r) for r in routes], dtype=int)

    def axis_position(self, route_index: np.ndarray, edge_ids, lane_pos_m: np.ndarray) -> np.ndarray:
        """Position on the common axis of vehicles at (route, edge, lane position).

        Raises
        ------
        KeyError
            An edge is not on the vehicle's route.
        """
        offset = np.array([self._edge_keys[(self.routes_[r], e)] for r, e in zip(route_index, edge_ids)])
        return offset + np.asarray(lane_pos_m, dtype=float)

    def at(self, column: str, axis_pos: np.ndarray) -> np.ndarray:
        """Designed ``column`` (one of s_m, x_m, y_m, z_m, grade_pct, slope_deg, curvature_1pm,
        heading_deg) at axis positions, linearly interpolated between samples."""
        return np.interp(axis_pos, self._axis, self._values[column])

    def sumo_slope_deg(self, route_index: np.ndarray, axis_pos: np.ndarray, length_m: np.ndarray) -> np.ndarray:
        """Designed slope of the chord from back to front, degrees: what ``getSlope`` reports.

        β_chord = atan2(z_front − z_back, |xy_front − xy_back|) with the back
        ``length_m`` of 3D arc behind the front (on a loop, a back before the
        lap start lies at the end of the lap; elsewhere it stops at the route
        start).
        """
        route_index = np.asarray(route_index)
        start = self._route_start[route_index]
        back = axis_pos - length_m
        wrap = self._is_loop[route_index] & (back < start)
        back = np.where(wrap, back + self._route_length[route_index], np.maximum(back, start))
        dz = self.at("z_m", axis_pos) - self.at("z_m", back)
        run = np.hypot(self.at("x_m", axis_pos) - self.at("x_m", back), self.at("y_m", axis_pos) - self.at("y_m", back))
        return np.degrees(np.arctan2(dz, run))
