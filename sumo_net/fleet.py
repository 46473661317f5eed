"""The trips of a fleet drawn from a :class:`~sumo_net.fleet_spec.FleetSpec`, and the SUMO route file.

:func:`draw_fleet` gives every truck its class, loads, route and departure;
:func:`write_routes` writes the SUMO route file: one vType per trip
(``vt_<vehicle_id>``) carrying its true mass and every truck parameter, the
routes, and the first trips' vehicles sorted by departure.  :func:`read_fleet`
reads it back.  A truck's trips after the first are SUMO vehicles
``<truck_id>.trip<k>`` that the runner inserts when the truck's previous trip
arrives; the route file carries their vTypes (``massgrade.trip``,
``massgrade.truck_id``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from sumo_net.files import write_text_atomic
from sumo_net.fleet_spec import DriverSpec, FleetSpec
from sumo_net.trucks import PARAM_PREFIX, TRUCK_CLASSES, TruckClass, truck_class_from_params, vtype_params

#: Air density SUMO's energy model uses in ½·ρ·A·c_w·v³, kg/m³.
SUMO_ENERGY_AIR_DENSITY = 1.2041
#: vType param holding the route name of the truck.
ROUTE_PARAM = PARAM_PREFIX + "route"

#: vType params of a later trip: the truck it belongs to and its number.
TRUCK_PARAM, TRIP_PARAM = PARAM_PREFIX + "truck_id", PARAM_PREFIX + "trip"
@dataclass(frozen=True)
class FleetEntry:
    """One trip of a truck as the route file describes it (``depart_s`` NaN for a trip after the first)."""

    vehicle_id: str
    truck_id: str
    route: str
    depart_s: float
    truck: TruckClass
    load_kg: float
    mass_kg: float
    driver: DriverSpec | None = None
    trip: int = 0


def trip_vehicle_id(truck_id: str, trip: int) -> str:
    """SUMO vehicle id of a truck's trip: the truck id for the first, ``<truck_id>.trip<k>`` after it."""
    return truck_id if trip == 0 else f"{truck_id}.trip{trip}"


def _counts(weights: dict[str, float], n: int) -> dict[str, int]:
    """Largest-remainder apportionment of ``n`` items to weights."""
    names = list(weights)
    share = np.array([weights[k] for k in names]) / sum(weights.values()) * n
    counts = np.floor(share).astype(int)
    order = np.argsort(-(share - counts), kind="stable")
    counts[order[: n - counts.sum()]] += 1
    return dict(zip(names, counts.tolist()))


def draw_fleet(fleet: FleetSpec, route_ids: list[str], start_edges: dict[str, str], seed: int) -> list[FleetEntry]:
    """Assign class, load, route and departure to every truck, deterministically by ``seed``.

    Class and route counts follow the shares exactly (largest remainder) and
    are shuffled with ``numpy.random.default_rng(seed)``; uniform loads are
    drawn from the same generator; fixed loads cycle within each class.
    Trucks that enter on the same first edge leave ``depart_spacing_s`` apart.

    Raises
    ------
    ValueError
        A route weight names a route the network does not have.
    """
    rng = np.random.default_rng(seed)
    weights = dict(fleet.route_weights) if fleet.route_weights is not None else {r: 1.0 for r in route_ids}
    for route in weights:
        if route not in route_ids:
            raise ValueError(f"[fleet]: routes: unknown route {route!r} (network has: {', '.join(route_ids)})")
    classes = [c for c, k in _counts(dict(fleet.class_shares), fleet.n_trucks).items() for _ in range(k)]
    routes = [r for r, k in _counts(weights, fleet.n_trucks).items() for _ in range(k)]
    classes = [classes[i] for i in rng.permutation(fleet.n_trucks)]
    routes = [routes[i] for i in rng.permutation(fleet.n_trucks)]
    uniform = rng.random(fleet.n_trucks)
    later_uniform = rng.random((fleet.n_trucks, fleet.trips_per_truck - 1))
    later_empty = rng.random((fleet.n_trucks, fleet.trips_per_truck - 1)) < fleet.empty_trip_share
    seen_in_class: dict[str, int] = {}
    next_depart: dict[str, float] = {}
    entries = []
    for i, (class_name, route) in enumerate(zip(classes, routes)):
        truck = TRUCK_CLASSES[class_name]
        k = seen_in_class.get(class_name, 0)
        seen_in_class[class_name] = k + 1
        edge = start_edges[route]
        depart = next_depart.get(edge, fleet.depart_start_s)
        next_depart[edge] = depart + fleet.depart_spacing_s
        truck_id = f"truck_{i:03d}"
        for trip in range(fleet.trips_per_truck):
            if trip and later_empty[i, trip - 1]:
                load = 0.0
            else:
                share = uniform[i] if trip == 0 else later_uniform[i, trip - 1]
                load = _trip_load(fleet, truck, k + trip, share)
            entries.append(FleetEntry(trip_vehicle_id(truck_id, trip), truck_id, route, depart if trip == 0 else np.nan,
                                      truck, load, truck.mass_kg(load), fleet.driver, trip))
    return sorted(entries, key=lambda e: (e.trip, e.depart_s, e.vehicle_id))


def _trip_load(fleet: FleetSpec, truck: TruckClass, index: int, uniform: float) -> float:
    """A trip's load: ``uniform`` of the payload, or the ``index``-th of the fixed loads (cycled)."""
    if fleet.load_mode == "uniform":
        return round(float(uniform) * truck.max_payload_kg, 1)
    value = fleet.load_values[index % len(fleet.load_values)]
    return value if fleet.load_mode == "kg" else round(value * truck.max_payload_kg, 1)


def energy_params(truck: TruckClass) -> dict[str, str]:
    """Params of SUMO's energy model (``emissionClass="Energy/unknown"``) for this truck.

    Configured so that ``getElectricityConsumption`` (Wh/s) × 3600 is the net
    wheel power, an independent truth for the plant's:

    .. math::

        P = m g \\sin\\beta\\, v + (m + m_{rot})\\, a\\,(v - a\\Delta t/2)
            + \\tfrac12\\, 1.2041\\, A\\, c_w v^3 + c_{roll}\\, m g v .

    SUMO's air density is fixed at 1.2041 kg/m³: with c_w = 1 and
    A = ρ·C_dA / 1.2041 the drag equals the class's ½·ρ·C_dA·v³.  Rolling
    c_roll = f (SUMO's rolling term has no cos β: 0.25 % of the rolling force
    at 7 %), no rotating mass, no radial drag, unit propulsion and
    recuperation efficiencies, no auxiliaries.  The truck's rotating mass
    depends on the engaged gear (``true.inertial_mass_kg`` of the recording),
    which a vType parameter cannot follow: SUMO's power is that of the
    translating mass, and (m_eq − m)·a·v is what the plant's power adds to it.
    """
    return {
        "frontSurfaceArea": repr(truck.drag_area_m2 * truck.air_density_kgpm3 / SUMO_ENERGY_AIR_DENSITY),
        "airDragCoefficient": "1.0",
        "rollDragCoefficient": repr(truck.rolling_resistance),
        "rotatingMass": "0.0",
        "radialDragCoefficient": "0.0",
        "propulsionEfficiency": "1.0",
        "recuperationEfficiency": "1.0",
        "constantPowerIntake": "0.0",
    }


def write_routes(entries: list[FleetEntry], route_edges: dict[str, list[str]], loops: set[str], loop_repeats: int, path: Path) -> Path:
    """Write the SUMO route file (vTypes, routes, vehicles sorted by departure).

    Each trip's vType ``vt_<vehicle_id>``: ``vClass="truck"``, ``carFollowModel="Krauss"`` (not KraussPS: see README, "Why not KraussPS"),
    ``length`` of the class, ``mass`` = curb + load, ``emissionClass="Energy/unknown"``,
    params :func:`sumo_net.trucks.vtype_params`, :func:`energy_params` and
    ``massgrade.route``, and the driver's ``accel`` / ``decel`` when the
    entry has a :class:`DriverSpec`; a trip after the first also ``massgrade.truck_id`` and
    ``massgrade.trip``, and no ``<vehicle>`` (the runner inserts it).  Loop routes get
    ``repeat = loop_repeats − 1`` (SUMO's ``repeat`` counts extra laps).
    """
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    for e in entries:
        driver = "" if e.driver is None else f' accel="{e.driver.accel_mps2!r}" decel="{e.driver.decel_mps2!r}"'
        lines.append(
            f'    <vType id="vt_{e.vehicle_id}" vClass="truck" carFollowModel="Krauss" length="{e.truck.length_m!r}" '
            f'mass="{e.mass_kg!r}" emissionClass="Energy/unknown"{driver}>'
        )
        params = {**vtype_params(e.truck, e.load_kg), ROUTE_PARAM: e.route, **energy_params(e.truck)}
        if e.trip:
            params.update({TRUCK_PARAM: e.truck_id, TRIP_PARAM: str(e.trip)})
        lines += [f"        <param key={quoteattr(k)} value={quoteattr(v)}/>" for k, v in params.items()]
        lines.append("    </vType>")
    for route, edges in route_edges.items():
        repeat = f' repeat="{loop_repeats - 1}"' if route in loops and loop_repeats > 1 else ""
        lines.append(f'    <route id={quoteattr(route)} edges="{" ".join(edges)}"{repeat}/>')
    for e in (e for e in entries if e.trip == 0):
        lines.append(
            f'    <vehicle id={quoteattr(e.vehicle_id)} type="vt_{e.vehicle_id}" route={quoteattr(e.route)} '
            f'depart="{e.depart_s:.2f}" departLane="best" departSpeed="max"/>'
        )
    lines.append("</routes>")
    return write_text_atomic(path, "\n".join(lines) + "\n")


def read_fleet(route_file: str | Path) -> dict[str, FleetEntry]:
    """Read the trucks of a route file: SUMO vehicle id -> :class:`FleetEntry` (every trip).

    Every vehicle's vType must carry the massgrade params
    (:func:`sumo_net.trucks.truck_class_from_params`) and a ``mass``
    attribute equal to curb + load.  The route name comes from the vehicle's
    ``route`` attribute (or the ``massgrade.route`` param).

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not XML, a vehicle with an unknown vType, a vType with a missing or
        bad param or a ``mass`` that disagrees with its params; the message
        names the file and the vType.
    """
    route_file = Path(route_file)
    if not route_file.is_file():
        raise FileNotFoundError(f"route file not found: {route_file}")
    try:
        root = ET.parse(route_file).getroot()
    except ET.ParseError as err:
        raise ValueError(f"{route_file}: not valid XML ({err})") from None
    vtypes, later = {}, {}
    for vt in root.iter("vType"):
        vt_id = vt.get("id")
        source = f"{route_file}: vType '{vt_id}'"
        params = {p.get("key"): p.get("value") for p in vt.findall("param")}
        truck, load = truck_class_from_params(params, source)
        try:
            mass = float(vt.get("mass"))
        except (TypeError, ValueError):
            raise ValueError(f"{source}: attribute 'mass' = {vt.get('mass')!r} is not a number") from None
        if abs(mass - truck.mass_kg(load)) > 1e-6 * mass:
            raise ValueError(f"{source}: attribute 'mass' = {mass!r} differs from curb + load = {truck.mass_kg(load)!r}")
        vtypes[vt_id] = (truck, load, mass, params.get(ROUTE_PARAM), _read_driver(vt, source))
        if TRIP_PARAM in params:
            fleet_trip = _later_trip(vt_id, params, vtypes[vt_id], source)
            later[fleet_trip.vehicle_id] = fleet_trip
    fleet = {}
    for vehicle in root.iter("vehicle"):
        vid, vt_id = vehicle.get("id"), vehicle.get("type")
        if vt_id not in vtypes:
            raise ValueError(f"{route_file}: vehicle '{vid}' has vType {vt_id!r} without massgrade params")
        truck, load, mass, route_param, driver = vtypes[vt_id]
        route = vehicle.get("route") or route_param
        truck_id = vt_id[3:] if vt_id.startswith("vt_") else vid
        fleet[vid] = FleetEntry(vid, truck_id, route, float(vehicle.get("depart", 0.0)), truck, load, mass, driver)
    return {**fleet, **later}


def _later_trip(vt_id: str, params: dict[str, str], vtype: tuple, source: str) -> FleetEntry:
    """The trip after the first that a vType with ``massgrade.trip`` describes."""
    truck, load, mass, route, driver = vtype
    try:
        trip = int(params[TRIP_PARAM])
    except ValueError:
        raise ValueError(f"{source}: vType param '{TRIP_PARAM}' = {params[TRIP_PARAM]!r} is not an integer") from None
    if trip < 1 or TRUCK_PARAM not in params or route is None:
        raise ValueError(f"{source}: a later trip needs '{TRIP_PARAM}' >= 1, '{TRUCK_PARAM}' and '{ROUTE_PARAM}'")
    return FleetEntry(vt_id[3:], params[TRUCK_PARAM], route, np.nan, truck, load, mass, driver, trip)


def _read_driver(vtype: ET.Element, source: str) -> DriverSpec | None:
    """The vType's ``accel`` / ``decel`` as a :class:`DriverSpec`; None when it sets neither."""
    attributes = {key: vtype.get(attr) for key, attr in (("accel_mps2", "accel"), ("decel_mps2", "decel"))}
    if all(v is None for v in attributes.values()):
        return None
    try:
        values = {k: float(v) for k, v in attributes.items() if v is not None}
    except ValueError:
        raise ValueError(f"{source}: attribute accel / decel = {attributes!r} is not a number") from None
    return DriverSpec.validate(values, source)
