"""Truth tables for a user's own SUMO network that carries elevation.

:func:`load_user_network` derives the same tables as a built scenario
(:mod:`sumo_net.truth`) from the 3D lane shapes of an existing ``.net.xml``
read with sumolib.  Along each lane's polyline, samples are placed at most
``step_m`` apart (every shape point kept); the grade of a sample is that of
the shape segment it starts (what ``vehicle.getSlope`` reads, since SUMO's
lanes are straight 3D segments) and the plan curvature is the signed Menger
curvature 4·area/(a·b·c) of three consecutive shape points, interpolated
between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import sumolib

from sumo_net.files import write_csv_atomic
from sumo_net.truth import EdgeSamples, geometry_table, route_tables

#: How to give a network elevation, quoted in the error for a flat net.
HOW_TO_ADD_ELEVATION = (
    "add elevation with netconvert --heightmap.geotiffs FILE.tif (or --heightmap.shapefiles FILE.shp), "
    "or give z in the plain node file (<node z=...>) and 3D edge shapes (shape=\"x,y,z ...\")"
)


@dataclass(frozen=True)
class NetworkTruth:
    """Truth tables of a network: per-sample ``truth``, per-edge ``edges``, per-route ``geometry``."""

    truth: pd.DataFrame
    edges: pd.DataFrame
    geometry: pd.DataFrame


def load_user_network(
    net_file: str | Path,
    routes: dict[str, list[str]],
    out_dir: str | Path | None = None,
    step_m: float = 2.0,
) -> NetworkTruth:
    """Derive slope and curvature truth for routes on a user's network.

    Parameters
    ----------
    net_file : path
        A SUMO ``.net.xml`` with 3D lane shapes.
    routes : dict
        Route name -> edge ids in driving order (consecutive edges must connect).
    out_dir : path, optional
        If given, write ``<stem>.truth.csv``, ``<stem>.edges.csv`` and
        ``<stem>.geometry.csv`` there (stem = net file name without ``.net.xml``).
    step_m : float
        Largest sample spacing, m.

    Raises
    ------
    FileNotFoundError
        No such net file.
    ValueError
        The net has no elevation (the message says how to add it), a route
        names an unknown edge, or two consecutive edges do not connect.
    """
    net_file = Path(net_file)
    if not net_file.is_file():
        raise FileNotFoundError(f"network file not found: {net_file}")
    net = sumolib.net.readNet(str(net_file), withInternal=False)
    if not any(z != 0.0 for edge in net.getEdges() for _, _, z in edge.getLanes()[0].getShape3D()):
        raise ValueError(f"{net_file}: the network has no elevation (every z is 0); {HOW_TO_ADD_ELEVATION}")
    if not routes:
        raise ValueError(f"{net_file}: routes is empty; give route name -> list of edge ids")
    truths, edge_tables = [], []
    for name, edge_ids in routes.items():
        edges = []
        for k, edge_id in enumerate(edge_ids):
            if not net.hasEdge(edge_id):
                raise ValueError(f"{net_file}: route {name!r}: unknown edge {edge_id!r}")
            edge = net.getEdge(edge_id)
            if k and edges[-1][1].getToNode() != edge.getFromNode():
                raise ValueError(f"{net_file}: route {name!r}: edge {edge_ids[k - 1]!r} does not lead to edge {edge_id!r}")
            edges.append((edge_id, edge))
        truth, summary = route_tables(name, [edge_samples(e, step_m) for _, e in edges])
        truths.append(truth)
        edge_tables.append(summary)
    truth = pd.concat(truths, ignore_index=True)
    result = NetworkTruth(truth, pd.concat(edge_tables, ignore_index=True), geometry_table(truth))
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        stem = net_file.name.removesuffix(".xml").removesuffix(".net")
        write_csv_atomic(result.truth, out_dir / f"{stem}.truth.csv")
        write_csv_atomic(result.edges, out_dir / f"{stem}.edges.csv")
        write_csv_atomic(result.geometry, out_dir / f"{stem}.geometry.csv")
    return result


def edge_samples(edge: sumolib.net.edge.Edge, step_m: float) -> EdgeSamples:
    """Samples of an edge's first lane shape (see module docstring)."""
    shape = np.array(edge.getLanes()[0].getShape3D(), dtype=float)
    d2 = np.hypot(np.diff(shape[:, 0]), np.diff(shape[:, 1]))
    keep = np.concatenate([[True], d2 > 1e-9])
    shape, vertex_s = shape[keep], np.concatenate([[0.0], np.cumsum(d2[d2 > 1e-9])])
    seg_grade = np.diff(shape[:, 2]) / np.diff(vertex_s)
    stations = np.concatenate(
        [np.linspace(a, b, int(np.ceil((b - a) / step_m)) + 1)[:-1] for a, b in zip(vertex_s[:-1], vertex_s[1:])]
        + [vertex_s[-1:]]
    )
    segment = np.clip(np.searchsorted(vertex_s, stations, side="right") - 1, 0, len(seg_grade) - 1)
    x, y, z = (np.interp(stations, vertex_s, shape[:, i]) for i in range(3))
    heading = np.unwrap(np.arctan2(np.diff(shape[:, 1]), np.diff(shape[:, 0])))
    return EdgeSamples(
        id=edge.getID(),
        road=edge.getID(),
        x_m=x,
        y_m=y,
        z_m=z,
        grade=seg_grade[segment],
        curvature_1pm=np.interp(stations, vertex_s, _menger_curvature(shape[:, :2])),
        heading_rad=heading[segment],
        speed_mps=edge.getSpeed(),
    )


def _menger_curvature(xy: np.ndarray) -> np.ndarray:
    """Signed curvature at every polyline vertex: 4·area/(a·b·c) of it and its neighbours.

    The two end vertices take their neighbour's value (0 for a single segment).
    """
    kappa = np.zeros(len(xy))
    if len(xy) < 3:
        return kappa
    p, q, r = xy[:-2], xy[1:-1], xy[2:]
    cross = (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])
    a = np.linalg.norm(q - p, axis=1)
    b = np.linalg.norm(r - q, axis=1)
    c = np.linalg.norm(r - p, axis=1)
    kappa[1:-1] = 2.0 * cross / (a * b * c)
    kappa[0], kappa[-1] = kappa[1], kappa[-2]
    return kappa
