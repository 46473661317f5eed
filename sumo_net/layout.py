"""Place the roads of a spec in the plane, sample them and cut them into edges.

Roads are placed in spec order: a road starts at its ``from`` node's pose;
its end defines the ``to`` node's pose, or — if that node is already placed —
must arrive there (position within :data:`CLOSURE_TOL_M`, which is then
distributed linearly along the road; heading, elevation and grade equal).

Each road is cut into edges at speed-zone changes: every plan element gets
the speed limit v = min(v_cap, sqrt(a_lat · R_min)) (floored to 5 km/h), equal
neighbours join, zones shorter than ``min_edge_m`` merge into their nearest
neighbour (taking the lower limit) and zones longer than ``max_edge_m`` are
split evenly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sumo_net.alignment import Alignment
from sumo_net.profile import VerticalProfile
from sumo_net.spec import NetworkSpec, RoadSpec

#: Largest plan-position mismatch accepted where a road closes on a placed node, m.
CLOSURE_TOL_M = 1.0
#: Speed limits are floored to multiples of this, m/s (5 km/h).
SPEED_QUANTUM_MPS = 5.0 / 3.6


@dataclass(frozen=True)
class Pose:
    """Position (m), heading (rad, counter-clockwise from east), elevation (m), grade (fraction)."""

    x_m: float
    y_m: float
    heading_rad: float
    z_m: float
    grade: float


@dataclass(frozen=True)
class EdgeGeometry:
    """One SUMO edge: a slice ``start:stop+1`` of its road's samples."""

    id: str
    road: str
    from_node: str
    to_node: str
    start: int
    stop: int
    speed_mps: float


@dataclass
class RoadGeometry:
    """A road sampled at stations ``s_m`` (≤ spec.step_m apart) and its edges.

    Arrays: ``s_m`` station from the road start (m), ``x_m``, ``y_m``, ``z_m``
    (m), ``grade`` (dz/ds), ``curvature_1pm`` (signed, left positive),
    ``heading_rad``.
    """

    id: str
    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    z_m: np.ndarray
    grade: np.ndarray
    curvature_1pm: np.ndarray
    heading_rad: np.ndarray
    edges: list[EdgeGeometry]

    @property
    def length_m(self) -> float:
        """Horizontal length, m."""
        return float(self.s_m[-1])


@dataclass
class Layout:
    """All roads of a spec placed and sampled, with node poses."""

    spec: NetworkSpec
    nodes: dict[str, Pose]
    roads: dict[str, RoadGeometry]

    @classmethod
    def from_spec(cls, spec: NetworkSpec) -> Layout:
        """Place, sample and cut every road of ``spec``.

        Raises
        ------
        ValueError
            A road starts at an unplaced node, has a grade jump at its start,
            is shorter than its profile, or misses its closing node; the
            message names the spec, road and value.
        """
        nodes = {n.id: Pose(n.x_m, n.y_m, np.radians(n.heading_deg), n.z_m, n.grade_pct / 100) for n in spec.nodes}
        roads = {}
        for road in spec.roads:
            where = f"{spec.source}: road '{road.id}'"
            if road.from_node not in nodes:
                raise ValueError(f"{where}: 'from' = {road.from_node!r} is neither a declared node nor the end of an earlier road")
            geometry = _sample_road(road, nodes[road.from_node], spec, where)
            end = Pose(geometry.x_m[-1], geometry.y_m[-1], geometry.heading_rad[-1], geometry.z_m[-1], geometry.grade[-1])
            if road.to_node in nodes:
                _close(geometry, end, nodes[road.to_node], where)
            else:
                nodes[road.to_node] = end
            geometry.edges = _cut_edges(road, geometry, spec)
            roads[road.id] = geometry
        layout = cls(spec, nodes, roads)
        for route in spec.routes:
            layout.route_edges(route.id)  # validates connectivity
        return layout

    def route_edges(self, route_id: str) -> list[EdgeGeometry]:
        """Edges of a route in driving order.

        Raises
        ------
        ValueError
            Consecutive roads do not connect, or a loop route does not end
            where it starts.
        """
        route = next(r for r in self.spec.routes if r.id == route_id)
        specs = [self.spec.road(r) for r in route.roads]
        for a, b in zip(specs, specs[1:] + ([specs[0]] if route.loop else [])):
            if a.to_node != b.from_node:
                raise ValueError(
                    f"{self.spec.source}: route '{route.id}': road '{a.id}' ends at {a.to_node!r} but the next road "
                    f"'{b.id}' starts at {b.from_node!r}"
                )
        return [e for r in route.roads for e in self.roads[r].edges]


def _sample_road(road: RoadSpec, start: Pose, spec: NetworkSpec, where: str) -> RoadGeometry:
    alignment = Alignment(list(road.pieces), start.x_m, start.y_m, start.heading_rad)
    last_tangent = alignment.length_m - sum(road.tangents_m)
    if last_tangent <= 0:
        raise ValueError(
            f"{where}: 'tangents_m' sum {sum(road.tangents_m):g} m is not shorter than the road ({alignment.length_m:.1f} m)"
        )
    if abs(road.grades_pct[0] / 100 - start.grade) > 1e-9:
        raise ValueError(
            f"{where}: first grade {road.grades_pct[0]:g} % differs from the grade {start.grade * 100:g} % at its "
            f"start node {road.from_node!r} (the slope must be continuous)"
        )
    profile = VerticalProfile(road.grades_pct, [*road.tangents_m, last_tangent], road.vertical_curves_m, start.z_m, where)
    plan = alignment.sample(spec.step_m)
    return RoadGeometry(
        id=road.id,
        s_m=plan.s_m,
        x_m=plan.x_m,
        y_m=plan.y_m,
        z_m=profile.elevation(plan.s_m),
        grade=profile.grade(plan.s_m),
        curvature_1pm=plan.curvature_1pm,
        heading_rad=plan.heading_rad,
        edges=[],
    )


def _close(geometry: RoadGeometry, end: Pose, node: Pose, where: str) -> None:
    gap = np.hypot(node.x_m - end.x_m, node.y_m - end.y_m)
    turn = np.degrees(np.angle(np.exp(1j * (node.heading_rad - end.heading_rad))))
    if gap > CLOSURE_TOL_M or abs(turn) > 0.5 or abs(node.z_m - end.z_m) > 0.01 or abs(node.grade - end.grade) > 1e-9:
        raise ValueError(
            f"{where}: does not arrive at its 'to' node: position off by {gap:.2f} m, heading by {turn:.2f} deg, "
            f"elevation by {node.z_m - end.z_m:.3f} m, grade by {100 * (node.grade - end.grade):.3f} %"
        )
    share = geometry.s_m / geometry.length_m
    geometry.x_m = geometry.x_m + (node.x_m - end.x_m) * share
    geometry.y_m = geometry.y_m + (node.y_m - end.y_m) * share
    geometry.z_m = geometry.z_m + (node.z_m - end.z_m) * share


def _zone_speed(piece_kappa: float, cap_mps: float, lateral_accel: float) -> float:
    """v = min(cap, sqrt(a_lat / |κ|)), floored to :data:`SPEED_QUANTUM_MPS`."""
    v = cap_mps if piece_kappa == 0 else min(cap_mps, np.sqrt(lateral_accel / piece_kappa))
    return max(SPEED_QUANTUM_MPS, np.floor(v / SPEED_QUANTUM_MPS + 1e-9) * SPEED_QUANTUM_MPS)


def _cut_edges(road: RoadSpec, geometry: RoadGeometry, spec: NetworkSpec) -> list[EdgeGeometry]:
    bounds = np.concatenate([[0.0], np.cumsum([p.length_m for p in road.pieces])])
    zones = []  # [start_m, end_m, speed]
    for piece, a, b in zip(road.pieces, bounds[:-1], bounds[1:]):
        v = _zone_speed(max(abs(piece.kappa_start), abs(piece.kappa_end)), road.speed_cap_mps, spec.lateral_accel_mps2)
        if zones and zones[-1][2] == v:
            zones[-1][1] = b
        else:
            zones.append([a, b, v])
    while len(zones) > 1:
        lengths = [b - a for a, b, _ in zones]
        shortest = int(np.argmin(lengths))
        if lengths[shortest] >= spec.min_edge_m:
            break
        neighbours = [j for j in (shortest - 1, shortest + 1) if 0 <= j < len(zones)]
        other = min(neighbours, key=lambda j: abs(zones[j][2] - zones[shortest][2]))
        lo, hi = sorted((shortest, other))
        zones[lo : hi + 1] = [[zones[lo][0], zones[hi][1], min(zones[lo][2], zones[hi][2])]]
    cuts = []
    for a, b, v in zones:
        parts = int(np.ceil((b - a) / spec.max_edge_m))
        cuts.extend((a + (b - a) * k / parts, v) for k in range(parts))
    index = [int(np.argmin(np.abs(geometry.s_m - a))) for a, _ in cuts] + [len(geometry.s_m) - 1]
    node_ids = [road.from_node] + [f"{road.id}.{k}" for k in range(1, len(cuts))] + [road.to_node]
    return [
        EdgeGeometry(f"{road.id}_{k}", road.id, node_ids[k], node_ids[k + 1], index[k], index[k + 1], float(v))
        for k, (_, v) in enumerate(cuts)
    ]
