"""A scenario on a user's own SUMO network: the experiment file's ``[network] net = …`` form.

::

    [network]
    net = "hills.net.xml"                      # relative to the experiment file; needs elevation
    routes = { north = ["e1", "e2", "e3"], south = ["-e3", "-e2", "-e1"] }   # name -> edges in order

:func:`build_user_scenario` writes the same files as
:func:`sumo_net.scenario.build_scenario` does for a designed network, so the
runner and the analysis read both alike: the net (copied, so the run
directory holds everything it drove), the route file of the drawn fleet, the
``.sumocfg`` and the truth tables of :func:`sumo_net.user_net.load_user_network`
(slope and curvature from the net's 3D lane shapes).  A user's routes are
driven once (no loops) and their ``route_class`` is ``"user"``.
"""

from __future__ import annotations

import hashlib
import shutil
from dataclasses import dataclass
from pathlib import Path

from sumo_net.files import write_atomically, write_csv_atomic
from sumo_net.fleet import draw_fleet, write_routes
from sumo_net.fleet_spec import FleetSpec
from sumo_net.scenario import Scenario, build_scenario, write_sumocfg
from sumo_net.spec import NetworkSpec
from sumo_net.user_net import load_user_network

#: ``route_class`` of a user's routes in the geometry table.
USER_ROUTE_CLASS = "user"
_KEYS = ("net", "routes")


@dataclass(frozen=True)
class UserNetworkSpec:
    """A user's ``.net.xml`` and the routes on it.

    Attributes
    ----------
    net_file : Path
        The network, resolved.
    routes : tuple of (str, tuple of str)
        (route name, edge ids in driving order) pairs.
    net_sha256 : str
        Hash of the net file's bytes (so a changed net changes the experiment's config hash).
    """

    net_file: Path
    routes: tuple[tuple[str, tuple[str, ...]], ...]
    net_sha256: str

    @property
    def name(self) -> str:
        """The scenario's file stem: the net file's name without ``.net.xml``."""
        return self.net_file.name.removesuffix(".xml").removesuffix(".net")

    @classmethod
    def validate(cls, table: dict, source: str, base: Path) -> UserNetworkSpec:
        """Build from the ``[network]`` table ``{net = …, routes = {name = [edges]}}``.

        The edges themselves are checked against the net when the scenario is
        built (:func:`sumo_net.user_net.load_user_network`).

        Raises
        ------
        FileNotFoundError
            No such net file.
        ValueError
            Unknown or missing key, or routes that are not a table of edge
            lists; the message names ``source``, the key and the value.
        """
        net, routes = table.get("net"), table.get("routes")
        if not isinstance(net, str) or not net.endswith(".net.xml"):
            raise ValueError(f"{source}: [network] net = {net!r} must be the path of a SUMO .net.xml file")
        unknown = sorted(set(table) - set(_KEYS))
        if unknown:
            raise ValueError(f"{source}: [network] unknown key {unknown[0]!r} (= {table[unknown[0]]!r}; "
                             f"allowed with net: {', '.join(_KEYS)})")
        path = (Path(base) / net).resolve()
        if not path.is_file():
            raise FileNotFoundError(f"{source}: [network] net = {net!r}: file not found ({path})")
        if not isinstance(routes, dict) or not routes:
            raise ValueError(f"{source}: [network] routes = {routes!r} must be a table route name -> [edge ids]")
        for name, edges in routes.items():
            if not isinstance(edges, list) or not edges or not all(isinstance(e, str) and e for e in edges):
                raise ValueError(f"{source}: [network] routes.{name} = {edges!r} must be a non-empty list of edge ids")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        return cls(path, tuple((name, tuple(edges)) for name, edges in routes.items()), digest)


def build_user_scenario(spec: UserNetworkSpec, fleet: FleetSpec, seed: int, out_dir: str | Path) -> Scenario:
    """Copy the net into ``out_dir``, draw the fleet on its routes and write routes, config and truth.

    Raises
    ------
    ValueError
        The net has no elevation, a route names an unknown edge or two of its
        edges do not connect (:func:`sumo_net.user_net.load_user_network`),
        or a ``[fleet] routes`` weight names a route that is not given.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    net_file = write_atomically(out_dir / f"{spec.name}.net.xml", lambda tmp: shutil.copyfile(spec.net_file, tmp))
    routes = {name: list(edges) for name, edges in spec.routes}
    truth = load_user_network(net_file, routes, out_dir=out_dir)
    geometry = truth.geometry.copy()
    geometry.insert(1, "route_class", USER_ROUTE_CLASS)
    geometry["loop"] = False
    geometry["n_edges"] = [len(routes[r]) for r in geometry["route"]]
    geometry_csv = write_csv_atomic(geometry, out_dir / f"{spec.name}.geometry.csv")
    entries = draw_fleet(fleet, list(routes), {r: edges[0] for r, edges in routes.items()}, seed)
    route_file = write_routes(entries, routes, set(), fleet.loop_repeats, out_dir / f"{spec.name}.rou.xml")
    sumocfg = write_sumocfg(out_dir / f"{spec.name}.sumocfg", net_file, route_file, seed)
    return Scenario(spec.name, net_file, route_file, sumocfg, geometry_csv, out_dir / f"{spec.name}.truth.csv",
                    out_dir / f"{spec.name}.edges.csv", tuple(routes), ())


def scenario_for(network: NetworkSpec | UserNetworkSpec, fleet: FleetSpec, seed: int, out_dir: str | Path) -> Scenario:
    """Build the scenario of an experiment's network: designed (:func:`build_scenario`) or a user's."""
    if isinstance(network, UserNetworkSpec):
        return build_user_scenario(network, fleet, seed, out_dir)
    return build_scenario(network, fleet, seed, out_dir)
