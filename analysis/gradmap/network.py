"""The road network a grade map is laid on: its edges cut into fixed-length segments, their topology and truth.

A segment is a piece of one SUMO edge in the edge's own coordinate, the lane
position p (m along the lane, 0 at the edge's start, as ``lane_pos_m`` and
SUMO's ``getLanePosition``).  An edge of length ℓ gets n = max(1, round(ℓ / L))
segments: [jL, (j+1)L) for j < n − 1 and the last one [(n−1)L, ℓ], so every
segment is between L/2 and 3L/2 long and none is a sliver.

The designed truth of a segment is the mean of the designed slope over it,

    truth_j = (1 / (p₁ − p₀)) ∫_{p₀}^{p₁} β(p) dp,

with β(p) the scenario truth table's ``slope_deg`` linearly interpolated in
``edge_pos_m`` (the first route of the table through the edge; NaN for an
edge the table does not hold).  The topology — each edge's from and to node
— comes from the scenario's ``.net.xml`` (read with sumolib).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import sumolib

#: Default segment length of a grade map, m.
SEGMENT_M = 50.0
#: Columns of :attr:`RoadNetwork.segments`.
SEGMENT_COLUMNS = ("edge", "segment", "segment_start_m", "segment_end_m", "length_m", "truth_slope_deg")


def check_segment_length(segment_m: float) -> float:
    """``segment_m`` as a float; ValueError naming the option when it is not a length > 0."""
    if isinstance(segment_m, bool) or not isinstance(segment_m, (int, float)) or not segment_m > 0:
        raise ValueError(f"--segment-m {segment_m!r}: the segment length must be a number > 0 (m), e.g. 50")
    return float(segment_m)


def segment_bounds(length_m: float, segment_m: float) -> np.ndarray:
    """The n + 1 boundaries of an edge's segments, m (module docstring)."""
    n = max(1, round(length_m / segment_m))
    return np.append(np.arange(n) * segment_m, length_m)


def mean_over(positions: np.ndarray, values: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """The mean of the piecewise-linear function (positions, values) over each [start, end] (trapezoid rule).

    ``positions`` must be increasing; the function is held constant beyond its ends.
    """
    grid = np.unique(np.concatenate([positions, start, end]))
    f = np.interp(grid, positions, values)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(grid))])
    return (np.interp(end, grid, integral) - np.interp(start, grid, integral)) / (end - start)


@dataclass(frozen=True)
class RoadNetwork:
    """The segments of a network's edges, each edge's nodes and length, and the route classes of its edges.

    Attributes
    ----------
    segments : DataFrame
        :data:`SEGMENT_COLUMNS`, one row per segment, edges in the net's order.
    edges : DataFrame
        edge, from_node, to_node, length_m (lane length, m), indexed by edge.
    node_z_m : Series
        Elevation of every node in the net, m (the datum of exported maps).
    edge_classes : DataFrame
        edge, route_class: one row per (edge, class of a route through it).
    segment_m : float
    """

    segments: pd.DataFrame
    edges: pd.DataFrame
    node_z_m: pd.Series
    edge_classes: pd.DataFrame
    segment_m: float

    @classmethod
    def read(cls, net_file: str | Path, truth_csv: str | Path | None = None, edges_csv: str | Path | None = None,
             geometry_csv: str | Path | None = None, segment_m: float = SEGMENT_M) -> RoadNetwork:
        """The network of ``net_file``; truth from the scenario's truth table, route classes from its
        edges and geometry tables (each optional)."""
        segment_m = check_segment_length(segment_m)
        net = sumolib.net.readNet(str(net_file), withInternal=False)
        rows = [(e.getID(), e.getFromNode().getID(), e.getToNode().getID(), e.getLanes()[0].getLength())
                for e in net.getEdges()]
        edges = pd.DataFrame(rows, columns=["edge", "from_node", "to_node", "length_m"]).set_index("edge", drop=False)
        node_z = pd.Series({n.getID(): (n.getCoord3D()[2] if len(n.getCoord3D()) > 2 else 0.0) for n in net.getNodes()})
        truth = pd.read_csv(truth_csv) if truth_csv is not None else None
        segments = pd.concat([_edge_segments(edge, length, segment_m, truth)
                              for edge, length in zip(edges["edge"], edges["length_m"])], ignore_index=True)
        return cls(segments, edges, node_z, _edge_classes(edges_csv, geometry_csv), segment_m)

    def segment_index(self, edge: np.ndarray, position_m: np.ndarray) -> np.ndarray:
        """Row of :attr:`segments` holding each (edge, lane position); −1 off the network's edges.

        A position beyond the edge's ends falls into its first or last segment.
        """
        edge = np.asarray(edge, dtype=object)
        position = np.asarray(position_m, dtype=float)
        rows = np.full(len(edge), -1, dtype=np.int64)
        first = self.segments.groupby("edge", sort=False).indices
        codes, names = pd.factorize(pd.Series(edge, dtype=object))
        for code, name in enumerate(names):
            if name not in first:
                continue
            where = codes == code
            block = first[name]
            starts = self.segments["segment_start_m"].to_numpy()[block]
            j = np.clip(np.searchsorted(starts, position[where], side="right") - 1, 0, len(block) - 1)
            rows[where] = block[j]
        return rows

    def classes_of(self, edges: pd.Series) -> list[str]:
        """The route classes with at least one of ``edges``, in the order of :attr:`edge_classes`."""
        present = self.edge_classes[self.edge_classes["edge"].isin(set(edges))]
        return list(dict.fromkeys(present["route_class"]))


def _edge_segments(edge: str, length_m: float, segment_m: float, truth: pd.DataFrame | None) -> pd.DataFrame:
    bounds = segment_bounds(length_m, segment_m)
    start, end = bounds[:-1], bounds[1:]
    samples = truth[truth["edge_id"] == edge] if truth is not None else None
    if samples is not None and len(samples):
        route = samples["route"].iloc[0]
        samples = samples[samples["route"] == route].sort_values("edge_pos_m", kind="stable")
        true = mean_over(samples["edge_pos_m"].to_numpy(), samples["slope_deg"].to_numpy(), start, end)
    else:
        true = np.full(len(start), np.nan)
    return pd.DataFrame({"edge": edge, "segment": np.arange(len(start)), "segment_start_m": start,
                         "segment_end_m": end, "length_m": end - start, "truth_slope_deg": true})


def _edge_classes(edges_csv: str | Path | None, geometry_csv: str | Path | None) -> pd.DataFrame:
    if edges_csv is None or geometry_csv is None:
        return pd.DataFrame({"edge": pd.Series(dtype=str), "route_class": pd.Series(dtype=str)})
    classes = pd.read_csv(geometry_csv).set_index("route")["route_class"]
    routes = pd.read_csv(edges_csv)[["route", "edge_id"]]
    table = pd.DataFrame({"edge": routes["edge_id"], "route_class": routes["route"].map(classes)})
    return table.drop_duplicates().reset_index(drop=True)
