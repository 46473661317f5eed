"""Drive the default network with libsumo: SUMO's slope must match the designed profile.

One libsumo simulation at a time (libsumo's rule): each test starts its own
and closes it.  Trucks on every route are compared with the chord slope
``getSlope`` reports (back to front, :meth:`TruthLookup.sumo_slope_deg`);
1 m probe cars on every route with the designed slope under their front.
Limits (issue #3): RMS ≤ 0.05°, max ≤ 0.3°.
"""

import libsumo
import numpy as np
import pytest

from sumo_net.fleet import read_fleet
from sumo_net.lookup import TruthLookup

RMS_LIMIT_DEG = 0.05
MAX_LIMIT_DEG = 0.3


@pytest.fixture(scope="module")
def drive(probe_scenario):
    """Drive one truck and one 1 m probe per route to the end; samples per vehicle."""
    fleet = read_fleet(probe_scenario.route_file)
    lookup = TruthLookup.from_csv(probe_scenario.truth_csv, probe_scenario.loop_routes)
    libsumo.start(["sumo", "-c", str(probe_scenario.sumocfg_file), "--step-length", "1.0", "--no-warnings", "true"])
    try:
        for route in probe_scenario.routes:
            probe = f"probe_{route}"
            libsumo.vehicletype.copy(f"vt_{next(e.truck_id for e in fleet.values() if e.route == route)}", f"vt_{probe}")
            libsumo.vehicletype.setLength(f"vt_{probe}", 1.0)
            libsumo.vehicle.add(probe, route, typeID=f"vt_{probe}", depart="30")
        routes = {**{v: e.route for v, e in fleet.items()}, **{f"probe_{r}": r for r in probe_scenario.routes}}
        samples = []
        while libsumo.simulation.getMinExpectedNumber() > 0:
            libsumo.simulationStep()
            ids = libsumo.vehicle.getIDList()
            if not ids:
                continue
            route_index = lookup.route_index([routes[v] for v in ids])
            axis = lookup.axis_position(
                route_index, [libsumo.vehicle.getRoadID(v) for v in ids], [libsumo.vehicle.getLanePosition(v) for v in ids]
            )
            length = np.array([libsumo.vehicle.getLength(v) for v in ids])
            samples.append(
                {
                    "probe": np.array([v.startswith("probe_") for v in ids]),
                    "route": route_index,
                    "sumo": np.array([libsumo.vehicle.getSlope(v) for v in ids]),
                    "chord": lookup.sumo_slope_deg(route_index, axis, length),
                    "point": lookup.at("slope_deg", axis),
                    "s_m": lookup.at("s_m", axis),
                }
            )
    finally:
        libsumo.close()
    return lookup, {k: np.concatenate([s[k] for s in samples]) for k in samples[0]}


def _stats(error):
    return float(np.sqrt(np.mean(error**2))), float(np.abs(error).max())


@pytest.mark.sumo
def test_every_route_is_driven_end_to_end(drive, probe_scenario):
    lookup, d = drive
    lengths = dict(zip(lookup.routes_, lookup._route_length))
    for r, route in enumerate(lookup.routes_):
        reached = d["s_m"][(d["route"] == r) & d["probe"]]
        assert reached.max() >= 0.98 * lengths[route], route
        assert reached.min() <= 0.02 * lengths[route], route


@pytest.mark.sumo
def test_truck_slope_matches_design_chord(drive, record_property):
    lookup, d = drive
    trucks = ~d["probe"]
    for r, route in enumerate(lookup.routes_):
        pick = trucks & (d["route"] == r)
        rms, worst = _stats(d["sumo"][pick] - d["chord"][pick])
        record_property(f"truck_{route}_rms_max_deg", (rms, worst))
        print(f"truck slope vs designed chord on {route}: RMS {rms:.5f} deg, max {worst:.5f} deg, n={pick.sum()}")
        assert rms <= RMS_LIMIT_DEG and worst <= MAX_LIMIT_DEG, route


@pytest.mark.sumo
def test_probe_slope_matches_design_at_its_front(drive, record_property):
    lookup, d = drive
    for r, route in enumerate(lookup.routes_):
        pick = d["probe"] & (d["route"] == r)
        rms, worst = _stats(d["sumo"][pick] - d["point"][pick])
        record_property(f"probe_{route}_rms_max_deg", (rms, worst))
        print(f"probe slope vs designed slope on {route}: RMS {rms:.5f} deg, max {worst:.5f} deg, n={pick.sum()}")
        assert rms <= RMS_LIMIT_DEG and worst <= MAX_LIMIT_DEG, route


@pytest.mark.sumo
def test_long_trucks_see_the_chord_not_the_point_slope(drive):
    """Documents SUMO 1.28: on vertical curves a 16.5 m truck's getSlope departs from the point slope."""
    _, d = drive
    trucks = ~d["probe"]
    chord_rms, _ = _stats(d["sumo"][trucks] - d["chord"][trucks])
    point_rms, point_max = _stats(d["sumo"][trucks] - d["point"][trucks])
    assert point_max > 0.3 and point_rms > 5 * chord_rms


@pytest.mark.sumo
def test_sumocfg_loads_and_vtypes_carry_the_truth(default_scenario):
    fleet = read_fleet(default_scenario.route_file)
    libsumo.start(["sumo", "-c", str(default_scenario.sumocfg_file), "--no-warnings", "true"])
    try:
        for _ in range(5):
            libsumo.simulationStep()
        assert libsumo.vehicle.getIDCount() >= 1
        for entry in fleet.values():
            vtype = f"vt_{entry.truck_id}"
            assert libsumo.vehicletype.getMass(vtype) == pytest.approx(entry.mass_kg)
            assert libsumo.vehicletype.getEmissionClass(vtype).startswith("Energy/")  # SUMO 1.28 reports Energy/default
            assert libsumo.vehicletype.getParameter(vtype, "massgrade.route") == entry.route
    finally:
        libsumo.close()
