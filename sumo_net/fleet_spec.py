"""The fleet's description: which trucks, with which loads, on which routes, leaving when.

:class:`FleetSpec` is validated from a plain dict (the ``[fleet]`` table of an
experiment TOML)::

    n_trucks = 48
    classes = {rigid_6t = 0.5, tractor_40t = 0.5}   # shares, any positive weights
    load = "uniform"                # uniform in [0, max_payload] per truck
    # load = {kg = [0, 3000, 5000]}         fixed loads, cycled within each class
    # load = {fraction = [0, 0.5, 1.0]}     fixed shares of max payload, cycled
    routes = {highway = 1, mountain_pass = 1, rolling = 1, coupled = 1}   # default: all equal
    depart_spacing_s = 6.0          # between two trucks that enter on the same edge
    depart_start_s = 0.0
    loop_repeats = 3                # laps of loop routes
    trips_per_truck = 1             # trips each truck drives, one after the other
    empty_trip_share = 0.0          # share of the trips after the first that run empty (backhauls)
    turnaround_s = 120.0            # between a truck's arrival and its next trip's departure
    driver = {accel_mps2 = 0.1, decel_mps2 = 1.5}   # optional: SUMO vType accel / decel

A truck's trips after the first (``trips_per_truck`` > 1) drive its route
again, each with a load of its own: empty with probability
``empty_trip_share``, else drawn like the first.  They are SUMO vehicles
``<truck_id>.trip<k>`` (:mod:`sumo_net.fleet`).

:class:`DriverSpec` is the driver's wish: SUMO's car-following accelerates at
up to ``accel`` and brakes at up to ``decel`` (the plant still limits what the
truck can do).  Without it every vType keeps SUMO's truck defaults.

"""

from __future__ import annotations

from dataclasses import dataclass

from sumo_net.trucks import TRUCK_CLASSES

#: Keys of the ``[fleet]`` table.
FLEET_KEYS = {"n_trucks", "classes", "load", "routes", "depart_spacing_s", "depart_start_s", "loop_repeats",
               "trips_per_truck", "empty_trip_share", "turnaround_s", "driver"}
#: Most trucks of a fleet (and slots of a run).
MAX_TRUCKS = 100_000
#: Most trips per truck and laps of a loop route.
MAX_TRIPS = 1000
MAX_LOOP_REPEATS = 10_000
#: Upper bounds of the driver's accel / decel wish, m/s² (SUMO's truck emergencyDecel is 7).
MAX_DRIVER_ACCEL_MPS2 = 5.0
MAX_DRIVER_DECEL_MPS2 = 7.0


@dataclass(frozen=True)
class DriverSpec:
    """The driver's acceleration and deceleration wish, written as vType ``accel`` / ``decel``.

    Attributes
    ----------
    accel_mps2 : float
        SUMO ``accel``: the acceleration the driver asks for, in (0, 5] m/s².
    decel_mps2 : float
        SUMO ``decel``: the comfortable deceleration, in (0, 7] m/s².
    """

    accel_mps2: float
    decel_mps2: float

    @classmethod
    def validate(cls, value: object, source: str) -> DriverSpec:
        """Build from the ``driver`` table ``{accel_mps2 = …, decel_mps2 = …}``.

        Raises
        ------
        ValueError
            Not a table, unknown or missing key, or a value outside its range;
            the message names ``source``, the key and the value.
        """
        keys = ("accel_mps2", "decel_mps2")
        if not isinstance(value, dict):
            raise ValueError(f"{source}: driver = {value!r} must be a table {{accel_mps2 = …, decel_mps2 = …}}")
        unknown = sorted(set(value) - set(keys))
        if unknown:
            raise ValueError(f"{source}: driver: unknown key {unknown[0]!r} (= {value[unknown[0]]!r}; "
                             f"allowed: {', '.join(keys)})")
        limits = {"accel_mps2": MAX_DRIVER_ACCEL_MPS2, "decel_mps2": MAX_DRIVER_DECEL_MPS2}
        for key in keys:
            if key not in value:
                raise ValueError(f"{source}: driver: missing key {key!r}")
            v = value[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= limits[key]:
                raise ValueError(f"{source}: driver.{key} = {v!r} must be a number in (0, {limits[key]:g}] m/s²")
        return cls(float(value["accel_mps2"]), float(value["decel_mps2"]))


@dataclass(frozen=True)
class FleetSpec:
    """Validated fleet description (see module docstring).

    Attributes
    ----------
    n_trucks : int
    class_shares : tuple of (str, float)
        (truck class name, weight) pairs; weights are normalised when drawing.
    load_mode : str
        ``"uniform"``, ``"kg"`` or ``"fraction"``.
    load_values : tuple of float
        Fixed loads (kg) or payload fractions for the fixed modes.
    route_weights : tuple of (str, float), or None
        (route id, weight) pairs; None = all routes of the network equally.
    depart_spacing_s, depart_start_s : float
    loop_repeats : int
    trips_per_truck : int
        Trips per truck (≥ 1).
    empty_trip_share : float
        Probability that a trip after the first is empty, in [0, 1].
    turnaround_s : float
        Time between a truck's arrival and its next departure, s.
    driver : DriverSpec or None
        The driver's accel / decel wish; None = SUMO's truck defaults.
    """

    n_trucks: int = 48
    class_shares: tuple[tuple[str, float], ...] = (("rigid_6t", 0.5), ("tractor_40t", 0.5))
    load_mode: str = "uniform"
    load_values: tuple[float, ...] = ()
    route_weights: tuple[tuple[str, float], ...] | None = None
    depart_spacing_s: float = 6.0
    depart_start_s: float = 0.0
    loop_repeats: int = 3
    trips_per_truck: int = 1
    empty_trip_share: float = 0.0
    turnaround_s: float = 120.0
    driver: DriverSpec | None = None

    @classmethod
    def validate(cls, data: dict | None, source: str = "[fleet]") -> FleetSpec:
        """Build from a plain dict; missing keys take the defaults.

        Raises
        ------
        ValueError
            Unknown key, non-positive count, unknown truck class, negative
            load or share, load above the class's max payload, fraction
            outside [0, 1]; the message names ``source``, the key and the value.
        """
        data = dict(data or {})
        unknown = sorted(set(data) - FLEET_KEYS)
        if unknown:
            raise ValueError(f"{source}: unknown key {unknown[0]!r} (= {data[unknown[0]]!r}; "
                             f"allowed: {', '.join(sorted(FLEET_KEYS))})")
        n = data.get("n_trucks", cls.n_trucks)
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_TRUCKS:
            raise ValueError(f"{source}: n_trucks = {n!r} must be a positive integer (at most {MAX_TRUCKS})")
        classes = _weights(data.get("classes", dict(cls.class_shares)), f"{source}: classes")
        for name in classes:
            if name not in TRUCK_CLASSES:
                raise ValueError(f"{source}: classes: unknown truck class {name!r} (= {classes[name]!r}; known: "
                                 f"{', '.join(TRUCK_CLASSES)})")
        mode, values = _load(data.get("load", "uniform"), classes, source)
        routes = data.get("routes")
        route_weights = None if routes is None else tuple(_weights(routes, f"{source}: routes").items())
        spacing = _nonnegative(data, "depart_spacing_s", cls.depart_spacing_s, source)
        start = _nonnegative(data, "depart_start_s", cls.depart_start_s, source)
        repeats = data.get("loop_repeats", cls.loop_repeats)
        if isinstance(repeats, bool) or not isinstance(repeats, int) or not 1 <= repeats <= MAX_LOOP_REPEATS:
            raise ValueError(f"{source}: loop_repeats = {repeats!r} must be a positive integer "
                             f"(at most {MAX_LOOP_REPEATS})")
        trips = data.get("trips_per_truck", cls.trips_per_truck)
        if isinstance(trips, bool) or not isinstance(trips, int) or not 1 <= trips <= MAX_TRIPS:
            raise ValueError(f"{source}: trips_per_truck = {trips!r} must be a positive integer (at most {MAX_TRIPS})")
        empty = _nonnegative(data, "empty_trip_share", cls.empty_trip_share, source)
        if empty > 1:
            raise ValueError(f"{source}: empty_trip_share = {empty!r} must be in [0, 1]")
        turnaround = _nonnegative(data, "turnaround_s", cls.turnaround_s, source)
        driver = None if "driver" not in data else DriverSpec.validate(data["driver"], source)
        return cls(n, tuple(classes.items()), mode, values, route_weights, spacing, start, repeats, trips, empty,
                   turnaround, driver)


def _weights(value: object, where: str) -> dict[str, float]:
    if not isinstance(value, dict) or not value:
        raise ValueError(f"{where}: expected a table name -> weight, got {value!r}")
    for key, weight in value.items():
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not weight >= 0:
            raise ValueError(f"{where}: {key!r} = {weight!r} must be a non-negative number")
    if not sum(value.values()) > 0:
        raise ValueError(f"{where}: weights {value!r} sum to zero")
    return {k: float(v) for k, v in value.items()}


def _nonnegative(data: dict, key: str, default: float, source: str) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
        raise ValueError(f"{source}: {key} = {value!r} must be a non-negative number")
    return float(value)


def _load(value: object, classes: dict[str, float], source: str) -> tuple[str, tuple[float, ...]]:
    if value == "uniform":
        return "uniform", ()
    if not (isinstance(value, dict) and len(value) == 1 and next(iter(value)) in ("kg", "fraction")):
        raise ValueError(f"{source}: load = {value!r} must be \"uniform\", {{kg = [...]}} or {{fraction = [...]}}")
    mode, values = next(iter(value.items()))
    numbers = isinstance(values, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    if not numbers or not values:
        raise ValueError(f"{source}: load.{mode} = {values!r} must be a non-empty list of numbers")
    for v in values:
        if v < 0:
            raise ValueError(f"{source}: load.{mode} value {v!r} is negative")
        if mode == "fraction" and v > 1:
            raise ValueError(f"{source}: load.fraction value {v!r} is above 1 (full payload)")
        if mode == "kg":
            for name in classes:
                if v > TRUCK_CLASSES[name].max_payload_kg:
                    raise ValueError(
                        f"{source}: load.kg value {v!r} is above the max payload of {name} "
                        f"({TRUCK_CLASSES[name].max_payload_kg:g} kg)"
                    )
    return mode, tuple(float(v) for v in values)


