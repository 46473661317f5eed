"""Network specification: roads (plan + profile) and named routes, from TOML.

A spec file has top-level settings, anchor ``[[nodes]]`` with a pose,
``[[roads]]`` and ``[[routes]]``::

    name = "default"
    step_m = 2.0                 # sampling of shapes and truth, m (<= 5)
    lateral_accel_mps2 = 1.5     # speed limit v = sqrt(a_lat * R), capped per road
    min_edge_m = 150.0           # shorter speed zones merge into the slower neighbour
    max_edge_m = 1500.0          # longer ones are split

    [[nodes]]                    # anchor: a pose given outright
    id = "depot"
    x_m = 0.0
    y_m = 0.0
    z_m = 300.0
    heading_deg = 0.0            # counter-clockwise from east

    [[roads]]
    id = "access"
    from = "depot"
    to = "hub"                   # a new node: placed where the road ends
    speed_cap_kmh = 70
    elements = [{type = "straight", length_m = 500}]   # see alignment.element_pieces
    grades_pct = [0, 4, 0]       # tangent grades
    tangents_m = [100, 300]      # lengths of all but the last tangent (it fills the road)
    vertical_curve_m = 80        # one length for every PVI, or a list

    [[routes]]
    id = "highway"
    class = "highway"
    roads = ["access"]
    loop = false

A road starts at its ``from`` node's pose (position, heading, elevation,
grade); a road whose ``to`` node already exists must arrive there with the
same pose.  ``class`` is one of :data:`ROUTE_CLASSES`.
"""

from __future__ import annotations

import functools
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from sumo_net.files import read_toml
from sumo_net.alignment import MIN_TRUCK_RADIUS_M, Piece, element_pieces, finite_number

#: Route classes a route may declare.
ROUTE_CLASSES = ("highway", "mountain_pass", "rolling", "coupled")


@dataclass(frozen=True)
class NodeSpec:
    """Anchor node with a fixed pose (m, degrees counter-clockwise from east, percent)."""

    id: str
    x_m: float
    y_m: float
    z_m: float
    heading_deg: float
    grade_pct: float = 0.0


@dataclass(frozen=True)
class RoadSpec:
    """One road: plan elements, vertical profile, speed cap, end nodes."""

    id: str
    from_node: str
    to_node: str
    pieces: tuple[Piece, ...]
    grades_pct: tuple[float, ...]
    tangents_m: tuple[float, ...]
    vertical_curves_m: tuple[float, ...]
    speed_cap_mps: float


@dataclass(frozen=True)
class RouteSpec:
    """A named route: roads driven in order; ``loop`` routes end where they start."""

    id: str
    route_class: str
    roads: tuple[str, ...]
    loop: bool = False


@dataclass(frozen=True)
class NetworkSpec:
    """A whole network specification (see the module docstring for the file format)."""

    name: str
    nodes: tuple[NodeSpec, ...]
    roads: tuple[RoadSpec, ...]
    routes: tuple[RouteSpec, ...]
    step_m: float = 2.0
    lateral_accel_mps2: float = 1.5
    min_edge_m: float = 150.0
    max_edge_m: float = 1500.0
    min_radius_m: float = MIN_TRUCK_RADIUS_M
    source: str = field(default="<spec>", compare=False)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<spec>") -> NetworkSpec:
        """Validate a plain dict (e.g. a parsed TOML file) into a spec.

        Raises
        ------
        ValueError
            Unknown key, bad value, unknown route class, road or node; the
            message names ``source``, the key and the value.
        """
        top = {"name", "step_m", "lateral_accel_mps2", "min_edge_m", "max_edge_m", "min_radius_m",
               "nodes", "roads", "routes"}
        _no_unknown(data, top, source)
        numbers = top - {"name", "nodes", "roads", "routes"}
        settings = {k: _number(data, k, source, positive=True) for k in numbers if k in data}
        if settings.get("step_m", 2.0) > 5.0:
            raise ValueError(f"{source}: step_m = {settings['step_m']!r} must be at most 5 m")
        min_radius = settings.get("min_radius_m", MIN_TRUCK_RADIUS_M)
        if min_radius < MIN_TRUCK_RADIUS_M:
            raise ValueError(
                f"{source}: min_radius_m = {min_radius!r} is below the smallest radius a truck can turn "
                f"({MIN_TRUCK_RADIUS_M} m); it may only be raised"
            )
        nodes = tuple(_node(n, f"{source}: nodes[{i}]") for i, n in enumerate(_list(data, "nodes", source)))
        roads = tuple(_road(r, f"{source}: roads[{i}]", min_radius) for i, r in enumerate(_list(data, "roads", source)))
        routes = tuple(_route(r, f"{source}: routes[{i}]") for i, r in enumerate(_list(data, "routes", source)))
        road_ids = {r.id for r in roads}
        for i, route in enumerate(routes):
            for road in route.roads:
                if road not in road_ids:
                    raise ValueError(f"{source}: routes[{i}] '{route.id}': unknown road {road!r}")
        for kind, items in (("node", nodes), ("road", roads), ("route", routes)):
            ids = [item.id for item in items]
            duplicate = next((x for x in ids if ids.count(x) > 1), None)
            if duplicate is not None:
                raise ValueError(f"{source}: duplicate {kind} id {duplicate!r}")
        name = data.get("name", "scenario")
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"{source}: name = {name!r} must be letters, digits, '_' or '-'")
        return cls(name=name, nodes=nodes, roads=roads, routes=routes, source=source, **settings)

    @classmethod
    def from_toml(cls, path: str | Path) -> NetworkSpec:
        """Read and validate a spec file.

        Raises
        ------
        FileNotFoundError
            The file does not exist.
        ValueError
            The file is not valid TOML or not a valid spec.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"network spec file not found: {path}")
        return cls.from_dict(read_toml(path), source=str(path))

    @classmethod
    @functools.cache
    def default(cls) -> NetworkSpec:
        """The built-in default network (``sumo_net/specs/default.toml``)."""
        text = resources.files("sumo_net").joinpath("specs/default.toml").read_text(encoding="utf-8")
        return cls.from_dict(tomllib.loads(text), source="sumo_net/specs/default.toml")

    def road(self, road_id: str) -> RoadSpec:
        """The road with this id."""
        return next(r for r in self.roads if r.id == road_id)


def _no_unknown(data: dict, allowed: set[str], where: str) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a table, got {data!r}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} (= {data[unknown[0]]!r}; "
                         f"allowed: {', '.join(sorted(allowed))})")


def _list(data: dict, key: str, where: str) -> list:
    value = data.get(key)
    if not isinstance(value, list) or not value:
        raise ValueError(f"{where}: '{key}' must be a non-empty list of tables, got {value!r}")
    return value


def _number(data: dict, key: str, where: str, positive: bool = False, default: float | None = None) -> float:
    if key not in data:
        if default is None:
            raise ValueError(f"{where}: missing field '{key}'")
        return default
    value = finite_number(data[key])
    if value is None or (positive and not value > 0):
        raise ValueError(f"{where}: field '{key}' = {data[key]!r} must be a finite {'positive ' if positive else ''}"
                         "number")
    return value


def _numbers(values: object) -> bool:
    """``values`` is a list of finite numbers."""
    return isinstance(values, list) and all(finite_number(v) is not None for v in values)


def _text(data: dict, key: str, where: str) -> str:
    value = data.get(key)
    if not isinstance(value, str) or not value or any(c in value for c in " <>&\"'"):
        raise ValueError(f"{where}: field '{key}' = {value!r} must be a non-empty name "
                         "without spaces or XML characters")
    return value


def _node(data: dict, where: str) -> NodeSpec:
    _no_unknown(data, {"id", "x_m", "y_m", "z_m", "heading_deg", "grade_pct"}, where)
    return NodeSpec(
        id=_text(data, "id", where),
        x_m=_number(data, "x_m", where),
        y_m=_number(data, "y_m", where),
        z_m=_number(data, "z_m", where),
        heading_deg=_number(data, "heading_deg", where),
        grade_pct=_number(data, "grade_pct", where, default=0.0),
    )


def _road(data: dict, where: str, min_radius_m: float) -> RoadSpec:
    keys = {"id", "from", "to", "elements", "grades_pct", "tangents_m", "vertical_curve_m", "speed_cap_kmh"}
    _no_unknown(data, keys, where)
    road_id = _text(data, "id", where)
    where = f"{where} '{road_id}'"
    grades = data.get("grades_pct")
    tangents = data.get("tangents_m", [])
    if not _numbers(grades) or not grades:
        raise ValueError(f"{where}: field 'grades_pct' = {grades!r} must be a non-empty list of numbers")
    if not _numbers(tangents) or len(tangents) != len(grades) - 1:
        raise ValueError(f"{where}: field 'tangents_m' = {tangents!r} must list "
                         f"len(grades_pct) - 1 = {len(grades) - 1} lengths")
    curves = data.get("vertical_curve_m", 100.0)
    curves = [curves] * (len(grades) - 1) if finite_number(curves) is not None else curves
    if not _numbers(curves) or len(curves) != len(grades) - 1:
        raise ValueError(f"{where}: field 'vertical_curve_m' = {curves!r} must be a number "
                         "or one length per grade change")
    if not isinstance(data.get("elements"), list) or not data["elements"]:
        raise ValueError(f"{where}: field 'elements' = {data.get('elements')!r} must be a non-empty list "
                         "of element tables")
    return RoadSpec(
        id=road_id,
        from_node=_text(data, "from", where),
        to_node=_text(data, "to", where),
        pieces=tuple(element_pieces(data["elements"], where, min_radius_m)),
        grades_pct=tuple(float(g) for g in grades),
        tangents_m=tuple(float(t) for t in tangents),
        vertical_curves_m=tuple(float(c) for c in curves),
        speed_cap_mps=_number(data, "speed_cap_kmh", where, positive=True, default=80.0) / 3.6,
    )


def _route(data: dict, where: str) -> RouteSpec:
    _no_unknown(data, {"id", "class", "roads", "loop"}, where)
    route_id = _text(data, "id", where)
    route_class = data.get("class")
    if route_class not in ROUTE_CLASSES:
        raise ValueError(f"{where} '{route_id}': unknown route class 'class' = {route_class!r} "
                         f"(known: {', '.join(ROUTE_CLASSES)})")
    roads = data.get("roads")
    if not isinstance(roads, list) or not roads or not all(isinstance(r, str) for r in roads):
        raise ValueError(f"{where} '{route_id}': field 'roads' = {roads!r} must be a non-empty list of road ids")
    loop = data.get("loop", False)
    if not isinstance(loop, bool):
        raise ValueError(f"{where} '{route_id}': field 'loop' = {loop!r} must be true or false")
    return RouteSpec(id=route_id, route_class=route_class, roads=tuple(roads), loop=loop)
