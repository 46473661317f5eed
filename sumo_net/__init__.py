"""Scenarios for massgrade: hilly, winding freight networks built with SUMO's tools, and their truth.

:mod:`~sumo_net.alignment`: horizontal alignment: straights, arcs, clothoids
:mod:`~sumo_net.cli`: ``massgrade net build`` and ``massgrade net show``
:mod:`~sumo_net.files`: atomic file writes
:mod:`~sumo_net.fleet`: the trips of a fleet and the SUMO route file; ``read_fleet`` reads one back
:mod:`~sumo_net.fleet_spec`: the fleet's description (``FleetSpec``)
:mod:`~sumo_net.layout`: the roads of a spec placed in the plane, sampled, cut into edges
:mod:`~sumo_net.lookup`: ``TruthLookup``: designed slope, curvature, station by edge and lane position
:mod:`~sumo_net.netbuild`: the SUMO network from a layout, with netconvert
:mod:`~sumo_net.profile`: vertical profile: grades joined by parabolic vertical curves
:mod:`~sumo_net.scenario`: ``build_scenario``: network, fleet, SUMO config and truth tables
:mod:`~sumo_net.show`: plan view and elevation profile of every route, as PNG
:mod:`~sumo_net.spec`: ``NetworkSpec``: roads and named routes from TOML
:mod:`~sumo_net.summary`: the per-route geometry summary ``massgrade net build`` prints
:mod:`~sumo_net.trucks`: truck classes and their physical parameters
:mod:`~sumo_net.truth`: ground-truth tables along routes and per edge
:mod:`~sumo_net.user_net`: truth tables for a user's own SUMO network with elevation
:mod:`~sumo_net.user_scenario`: a scenario on a user's own network (``[network] net = ...``)
"""

from sumo_net.alignment import MIN_TRUCK_RADIUS_M, Alignment, element_pieces
from sumo_net.arguments import MAX_SEED, OneLineParser
from sumo_net.files import (
    read_toml, write_atomically, write_csv_atomic, write_figure_png, write_json, write_parquet, write_text_atomic,
)
from sumo_net.fleet import (
    SUMO_ENERGY_AIR_DENSITY, FleetEntry, draw_fleet, energy_params, read_fleet, trip_vehicle_id, write_routes,
)
from sumo_net.fleet_spec import FLEET_KEYS, MAX_TRUCKS, DriverSpec, FleetSpec
from sumo_net.layout import Layout
from sumo_net.lookup import TruthLookup
from sumo_net.netbuild import node_line, run_netconvert, sumo_binary
from sumo_net.profile import VerticalProfile
from sumo_net.scenario import Scenario, build_scenario, write_sumocfg
from sumo_net.show import show_scenario
from sumo_net.spec import ROUTE_CLASSES, NetworkSpec
from sumo_net.summary import format_table, geometry_summary
from sumo_net.trucks import RIGID_6T, TRACTOR_40T, TRUCK_CLASSES, TruckClass
from sumo_net.user_net import load_user_network
from sumo_net.user_scenario import UserNetworkSpec, scenario_for

__all__ = [
    "FLEET_KEYS", "MAX_SEED", "MAX_TRUCKS", "MIN_TRUCK_RADIUS_M", "RIGID_6T", "ROUTE_CLASSES",
    "SUMO_ENERGY_AIR_DENSITY", "TRACTOR_40T", "TRUCK_CLASSES", "Alignment", "DriverSpec", "FleetEntry", "FleetSpec",
    "Layout", "NetworkSpec", "OneLineParser", "Scenario", "TruckClass", "TruthLookup", "UserNetworkSpec",
    "VerticalProfile", "build_scenario", "draw_fleet", "element_pieces", "energy_params", "format_table",
    "geometry_summary", "load_user_network", "node_line", "read_fleet", "read_toml", "run_netconvert", "scenario_for",
    "show_scenario", "sumo_binary", "trip_vehicle_id", "write_atomically", "write_csv_atomic", "write_figure_png",
    "write_json", "write_parquet", "write_routes", "write_sumocfg", "write_text_atomic",
]
