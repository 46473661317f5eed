"""The learned road back in SUMO: plain XML with the map's elevation, netconvert, and an edgeData file.

**Elevation from the map.**  Along an edge of lane length ℓ the map's
slope m(p) (piecewise constant per segment; a segment without passes takes
the value interpolated between its edge's mapped segments) integrates to a
rise I(p) = ∫₀^p sin m(p') dp'.  The node elevations fit z_to − z_from = I(ℓ)
over the mapped edges by least squares (:func:`node_elevations`; exact on a
tree of roads, the closure residual spread over a loop's edges), each
connected part of the network anchored at the network's own elevation of one
node (slopes say nothing about absolute height).  Each lane shape point at
lane position p_i (its 3-D distance along the lane, scaled to ℓ) gets

    z_i = z_from + I(p_i) + (p_i / ℓ) · (z_to − z_from − I(ℓ)),

so the shape meets both nodes; the last term is the edge's share of the
closure residual.  An edge without any map keeps a straight
line between its nodes.  The plain files (``<stem>.nod.xml``,
``<stem>.edg.xml``: the network's plan geometry, lanes, speeds and
permissions) go through netconvert with the options the bench builds its own
networks with (:data:`sumo_net.netbuild.NETCONVERT_OPTIONS`).

:func:`net_segment_slopes` reads the built net back: the mean slope of a
segment [p₀, p₁] of its lane is asin((z(p₁) − z(p₀)) / (p₁ − p₀)).

**edgeData** (:func:`write_grade_edgedata`): per mapped edge the
length-weighted mean slope and stated std, the designed truth and the error,
in SUMO's meandata format (:mod:`analysis.maps.edgedata`;
``sampledSeconds`` there counts the edge's most passes over a segment).
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pandas as pd
import sumolib

from analysis.gradmap.network import RoadNetwork
from analysis.maps.edgedata import write_edgedata
from sumo_net.files import write_text_atomic
from sumo_net.netbuild import node_line, run_netconvert


#: Weight of a connected part's datum equation in :func:`node_elevations` (against 1 per edge).
_DATUM_WEIGHT = 1e3


def lane_positions(shape: np.ndarray, lane_length_m: float) -> np.ndarray:
    """Lane position of every point of a 3-D lane shape (cumulative 3-D length, scaled to the lane length), m."""
    step = np.linalg.norm(np.diff(shape, axis=0), axis=1)
    along = np.concatenate([[0.0], np.cumsum(step)])
    return along * (lane_length_m / along[-1]) if along[-1] > 0 else along


def edge_slope_profile(network: RoadNetwork, slope_rad: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{mapped edge: (segment boundaries, slope per segment)}, unmapped segments of a mapped edge interpolated."""
    profiles = {}
    for edge, rows in network.segments.groupby("edge", sort=False).indices.items():
        values = slope_rad[rows]
        mapped = np.isfinite(values)
        if not mapped.any():
            continue
        seg = network.segments.iloc[rows]
        centres = 0.5 * (seg["segment_start_m"].to_numpy() + seg["segment_end_m"].to_numpy())
        filled = np.interp(centres, centres[mapped], values[mapped])
        profiles[edge] = (np.append(seg["segment_start_m"].to_numpy(), seg["segment_end_m"].to_numpy()[-1]), filled)
    return profiles


def rise(bounds: np.ndarray, slope_rad: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """I(p) = ∫₀^p sin m dp' of the piecewise-constant profile at ``positions`` (beyond the ends: the end slopes)."""
    knots = np.concatenate([[0.0], np.cumsum(np.sin(slope_rad) * np.diff(bounds))])
    j = np.clip(np.searchsorted(bounds, positions, side="right") - 1, 0, len(slope_rad) - 1)
    return knots[j] + np.sin(slope_rad[j]) * (positions - bounds[j])


def node_elevations(network: RoadNetwork, profiles: dict) -> dict[str, float]:
    """Every node's elevation, m (module docstring).

    Least squares over the mapped edges e of z_to(e) − z_from(e) = I_e(ℓ_e),
    with the network's own elevation of the first node of each connected part
    as its datum (weight 10³); a node on no mapped edge keeps the network's
    elevation.
    """
    edges = network.edges[network.edges["edge"].isin(list(profiles))]
    nodes = list(pd.unique(edges[["from_node", "to_node"]].to_numpy().ravel()))
    column = {n: k for k, n in enumerate(nodes)}
    part = list(range(len(nodes)))  # union-find of the connected parts

    def root(k: int) -> int:
        while part[k] != k:
            part[k] = part[part[k]]
            k = part[k]
        return k

    rows, target = [], []
    for edge, start, end in zip(edges["edge"], edges["from_node"], edges["to_node"]):
        row = np.zeros(len(nodes))
        row[column[end]] += 1.0
        row[column[start]] -= 1.0
        rows.append(row)
        target.append(rise(*profiles[edge], np.array([edges.at[edge, "length_m"]]))[0])
        part[root(column[start])] = root(column[end])
    for k in sorted({root(k) for k in range(len(nodes))}):
        first = min(j for j in range(len(nodes)) if root(j) == k)
        row = np.zeros(len(nodes))
        row[first] = _DATUM_WEIGHT
        rows.append(row)
        target.append(_DATUM_WEIGHT * float(network.node_z_m.get(nodes[first], 0.0)))
    z = dict(network.node_z_m.astype(float)) if len(network.node_z_m) else {}
    if nodes:
        solution = np.linalg.lstsq(np.array(rows), np.array(target), rcond=None)[0]
        z.update({str(n): float(v) for n, v in zip(nodes, solution)})
    return z


def write_plain_xml(net_file: Path, network: RoadNetwork, slope_rad: np.ndarray, out_dir: Path,
                    stem: str) -> tuple[Path, Path]:
    """``<stem>.nod.xml`` and ``<stem>.edg.xml`` of the network with the map's elevation (module docstring)."""
    net = sumolib.net.readNet(str(net_file), withInternal=False)
    profiles = edge_slope_profile(network, slope_rad)
    z = node_elevations(network, profiles)
    nodes = [node_line(n.getID(), *n.getCoord()[:2], z[n.getID()]) for n in net.getNodes() if n.getID() in z]
    edges = []
    for edge in net.getEdges():
        lane = edge.getLanes()[0]
        shape = np.array(lane.getShape3D(), dtype=float)
        p = lane_positions(shape, lane.getLength())
        z0, z1 = z[edge.getFromNode().getID()], z[edge.getToNode().getID()]
        if edge.getID() in profiles:
            climb = rise(*profiles[edge.getID()], p)
            heights = z0 + climb + p / p[-1] * (z1 - z0 - climb[-1])
        else:
            heights = z0 + p / p[-1] * (z1 - z0)
        points = " ".join(f"{x:.4f},{y:.4f},{h:.4f}" for (x, y, _), h in zip(shape, heights))
        allow = " ".join(sorted(lane.getPermissions()))
        edges.append(f"    <edge id={quoteattr(edge.getID())} from={quoteattr(edge.getFromNode().getID())} "
                     f"to={quoteattr(edge.getToNode().getID())} numLanes=\"{edge.getLaneNumber()}\" "
                     f"speed=\"{edge.getSpeed():.4f}\" priority=\"{edge.getPriority()}\" spreadType=\"center\" "
                     f"allow={quoteattr(allow)} shape=\"{points}\"/>")
    nod = write_text_atomic(out_dir / f"{stem}.nod.xml", "<nodes>\n" + "\n".join(nodes) + "\n</nodes>\n")
    edg = write_text_atomic(out_dir / f"{stem}.edg.xml", "<edges>\n" + "\n".join(edges) + "\n</edges>\n")
    return nod, edg


def build_learned_net(net_file: Path, network: RoadNetwork, slope_rad: np.ndarray, out_dir: Path,
                      stem: str = "grade_map") -> tuple[Path, Path, Path]:
    """The plain XML and ``<stem>.net.xml`` built from it by netconvert; their paths."""
    nod, edg = write_plain_xml(net_file, network, slope_rad, out_dir, stem)
    return nod, edg, run_netconvert(nod, edg, out_dir / f"{stem}.net.xml")


def net_segment_slopes(net_file: Path, network: RoadNetwork) -> np.ndarray:
    """Mean slope of every segment of :attr:`RoadNetwork.segments` on the lanes of ``net_file``, rad (NaN: no edge)."""
    net = sumolib.net.readNet(str(net_file), withInternal=False)
    slopes = np.full(len(network.segments), np.nan)
    for edge, rows in network.segments.groupby("edge", sort=False).indices.items():
        if not net.hasEdge(edge):
            continue
        lane = net.getEdge(edge).getLanes()[0]
        shape = np.array(lane.getShape3D(), dtype=float)
        p = lane_positions(shape, lane.getLength())
        seg = network.segments.iloc[rows]
        start = np.clip(seg["segment_start_m"].to_numpy(), 0, p[-1])
        end = np.clip(seg["segment_end_m"].to_numpy(), 0, p[-1])
        climb = np.interp(end, p, shape[:, 2]) - np.interp(start, p, shape[:, 2])
        slopes[rows] = np.arcsin(np.clip(climb / (end - start), -1.0, 1.0))
    return slopes


def write_grade_edgedata(grade_map: pd.DataFrame, path: Path, interval_id: str) -> Path:
    """Per mapped edge of ``grade_map`` (the ``grade_map.parquet`` table) the edgeData attributes of the module
    docstring, ``gradmap_slope_deg`` … (``sumo-gui -n NET --edgedata-files FILE``, colour by edgeData)."""
    table = grade_map.assign(length_m=grade_map["segment_end_m"] - grade_map["segment_start_m"])
    table = table.assign(ws=table["slope_deg"] * table["length_m"], wsd=table["slope_std_deg"] * table["length_m"],
                         wt=table["truth_slope_deg"] * table["length_m"])
    per_edge = table.groupby("edge", sort=False).agg(length=("length_m", "sum"), ws=("ws", "sum"), wsd=("wsd", "sum"),
                                                     wt=("wt", "sum"), passes=("passes", "max"),
                                                     trucks=("trucks", "max"))
    out = pd.DataFrame({"edge_id": per_edge.index, "n_samples": per_edge["passes"].to_numpy(),
                        "n_trucks": per_edge["trucks"].to_numpy(),
                        "gradmap.slope_deg": (per_edge["ws"] / per_edge["length"]).to_numpy(),
                        "gradmap.slope_std_deg": (per_edge["wsd"] / per_edge["length"]).to_numpy(),
                        "gradmap.truth_slope_deg": (per_edge["wt"] / per_edge["length"]).to_numpy()})
    out["gradmap.error_deg"] = out["gradmap.slope_deg"] - out["gradmap.truth_slope_deg"]
    return write_edgedata(out, path, 0.0, 0.0, interval_id, 1.0)
