"""Build a whole scenario: network, fleet, SUMO config and truth tables.

:func:`build_scenario` is what ``massgrade net build`` calls.  Into
``out_dir`` it writes (``<name>`` is the spec's name):

* ``<name>.nod.xml``, ``<name>.edg.xml`` — the plain XML netconvert reads,
* ``<name>.net.xml`` — the SUMO network (3D lane shapes),
* ``<name>.rou.xml`` — one vType per truck, the routes, the vehicles,
* ``<name>.sumocfg`` — opens in sumo-gui as it is,
* ``<name>.truth.csv``, ``<name>.edges.csv`` — see :mod:`sumo_net.truth`,
* ``<name>.geometry.csv`` — per-route summary (:func:`sumo_net.truth.geometry_table`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from sumo_net.files import write_csv_atomic, write_text_atomic
from sumo_net.fleet import draw_fleet, write_routes
from sumo_net.fleet_spec import FleetSpec
from sumo_net.layout import Layout
from sumo_net.netbuild import build_net, lane_position_maps
from sumo_net.spec import NetworkSpec
from sumo_net.truth import EdgeSamples, geometry_table, route_tables


@dataclass(frozen=True)
class Scenario:
    """Files of a built scenario and its route names."""

    name: str
    net_file: Path
    route_file: Path
    sumocfg_file: Path
    geometry_csv: Path
    truth_csv: Path
    edges_csv: Path
    routes: tuple[str, ...]
    loop_routes: tuple[str, ...]

    @classmethod
    def from_dir(cls, directory: str | Path) -> Scenario:
        """The scenario built into ``directory`` (found by its one ``*.sumocfg``).

        Raises
        ------
        FileNotFoundError
            No such directory, no or several ``.sumocfg`` files, or a file missing.
        """
        directory = Path(directory)
        configs = sorted(directory.glob("*.sumocfg")) if directory.is_dir() else []
        if len(configs) != 1:
            raise FileNotFoundError(f"{directory}: expected exactly one scenario (*.sumocfg), found {len(configs)}")
        name = configs[0].name[: -len(".sumocfg")]
        paths = {s: directory / f"{name}.{s}" for s in ("net.xml", "rou.xml", "geometry.csv", "truth.csv", "edges.csv")}
        for path in paths.values():
            if not path.is_file():
                raise FileNotFoundError(f"scenario file missing: {path}")
        geometry = pd.read_csv(paths["geometry.csv"])
        return cls(
            name, paths["net.xml"], paths["rou.xml"], configs[0], paths["geometry.csv"], paths["truth.csv"],
            paths["edges.csv"], tuple(geometry["route"]), tuple(geometry.loc[geometry["loop"], "route"]),
        )


def resolve_spec(spec: NetworkSpec | str | Path | None) -> NetworkSpec:
    """A spec as given, read from a TOML path, or the built-in default for None."""
    if spec is None:
        return NetworkSpec.default()
    if isinstance(spec, NetworkSpec):
        return spec
    return NetworkSpec.from_toml(spec)


def layout_edge_samples(layout: Layout, route: str, lane_maps: dict[str, tuple[float, float]]) -> list[EdgeSamples]:
    """The designed samples of every edge of a route, in driving order.

    ``lane_maps`` (:func:`~sumo_net.netbuild.lane_position_maps`) turn
    design arc lengths into SUMO lane positions.
    """
    samples = []
    for edge in layout.route_edges(route):
        road = layout.roads[edge.road]
        part = slice(edge.start, edge.stop + 1)
        samples.append(
            EdgeSamples(
                edge.id, edge.road, road.x_m[part], road.y_m[part], road.z_m[part], road.grade[part],
                road.curvature_1pm[part], road.heading_rad[part], edge.speed_mps, *lane_maps[edge.id],
            )
        )
    return samples


def write_sumocfg(path: Path, net_file: Path, route_file: Path, seed: int) -> Path:
    """A ``.sumocfg`` with relative file names, begin 0 and SUMO's random seed."""
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<configuration>
    <input>
        <net-file value="{net_file.name}"/>
        <route-files value="{route_file.name}"/>
    </input>
    <time>
        <begin value="0"/>
    </time>
    <random_number>
        <seed value="{seed}"/>
    </random_number>
    <report>
        <no-step-log value="true"/>
    </report>
</configuration>
"""
    return write_text_atomic(path, text)


def build_scenario(
    spec: NetworkSpec | str | Path | None,
    fleet: FleetSpec | dict | None,
    seed: int,
    out_dir: str | Path,
) -> Scenario:
    """Build network, fleet, config and truth into ``out_dir``.

    Parameters
    ----------
    spec : NetworkSpec, path of a spec TOML, or None for the built-in default
    fleet : FleetSpec, the plain ``[fleet]`` dict, or None for the defaults
    seed : int
        Seeds the fleet draw and SUMO (same seed -> same bytes).
    out_dir : path
        Created if missing.

    Returns
    -------
    Scenario
    """
    spec = resolve_spec(spec)
    fleet = fleet if isinstance(fleet, FleetSpec) else FleetSpec.validate(fleet)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    layout = Layout.from_spec(spec)
    net_file = build_net(layout, out_dir)
    lane_maps = lane_position_maps(net_file, layout)

    route_ids = [r.id for r in spec.routes]
    loops = {r.id for r in spec.routes if r.loop}
    route_edges = {r: [e.id for e in layout.route_edges(r)] for r in route_ids}
    entries = draw_fleet(fleet, route_ids, {r: edges[0] for r, edges in route_edges.items()}, seed)
    route_file = write_routes(entries, route_edges, loops, fleet.loop_repeats, out_dir / f"{spec.name}.rou.xml")
    sumocfg = write_sumocfg(out_dir / f"{spec.name}.sumocfg", net_file, route_file, seed)

    truths, edge_tables = zip(*(route_tables(r, layout_edge_samples(layout, r, lane_maps)) for r in route_ids))
    truth = pd.concat(truths, ignore_index=True)
    geometry = geometry_table(truth)
    geometry.insert(1, "route_class", [r.route_class for r in spec.routes])
    geometry["loop"] = [r.loop for r in spec.routes]
    geometry["n_edges"] = [len(route_edges[r]) for r in route_ids]
    paths = {s: out_dir / f"{spec.name}.{s}" for s in ("truth.csv", "edges.csv", "geometry.csv")}
    write_csv_atomic(truth, paths["truth.csv"])
    write_csv_atomic(pd.concat(edge_tables, ignore_index=True), paths["edges.csv"])
    write_csv_atomic(geometry, paths["geometry.csv"])
    return Scenario(
        spec.name, net_file, route_file, sumocfg, paths["geometry.csv"], paths["truth.csv"], paths["edges.csv"],
        tuple(route_ids), tuple(r for r in route_ids if r in loops),
    )
