"""The fleet's optional driver: vType accel / decel, validated, written, read back, obeyed by SUMO."""

from __future__ import annotations

import libsumo
import numpy as np
import pytest

from sumo_net.fleet import read_fleet
from sumo_net.fleet_spec import DriverSpec, FleetSpec
from sumo_net.scenario import build_scenario

#: A 200 m road at 18 km/h, then 1 km at 72 km/h: a truck must speed up from 5 to 20 m/s.
SPEED_STEP_SPEC = """
name = "speed_step"
step_m = 2.0
lateral_accel_mps2 = 1.5
min_edge_m = 100.0
max_edge_m = 1500.0

[[nodes]]
id = "a"
x_m = 0.0
y_m = 0.0
z_m = 100.0
heading_deg = 0.0

[[roads]]
id = "slow"
from = "a"
to = "b"
speed_cap_kmh = 18
elements = [{type = "straight", length_m = 200}]
grades_pct = [0]
tangents_m = []
vertical_curve_m = 50

[[roads]]
id = "fast"
from = "b"
to = "c"
speed_cap_kmh = 72
elements = [{type = "straight", length_m = 1000}]
grades_pct = [0]
tangents_m = []
vertical_curve_m = 50

[[routes]]
id = "straight"
class = "highway"
roads = ["slow", "fast"]
"""


def test_driver_is_optional_and_validated():
    assert FleetSpec.validate({}).driver is None
    spec = FleetSpec.validate({"driver": {"accel_mps2": 0.2, "decel_mps2": 3}})
    assert spec.driver == DriverSpec(0.2, 3.0)


@pytest.mark.parametrize(
    "driver, message",
    [
        (0.3, "driver = 0.3 must be a table"),
        ({"accel_mps2": 0.3}, "driver: missing key 'decel_mps2'"),
        ({"accel_mps2": 0.3, "decel_mps2": 2.0, "tau": 1.0}, "driver: unknown key 'tau'"),
        ({"accel_mps2": 0.0, "decel_mps2": 2.0}, "driver.accel_mps2 = 0.0 must be a number in (0, 5]"),
        ({"accel_mps2": 0.3, "decel_mps2": 9.0}, "driver.decel_mps2 = 9.0 must be a number in (0, 7]"),
        ({"accel_mps2": True, "decel_mps2": 2.0}, "driver.accel_mps2 = True"),
    ],
)
def test_bad_driver_names_source_key_and_value(driver, message):
    with pytest.raises(ValueError, match="exp.toml: \\[fleet\\]") as err:
        FleetSpec.validate({"driver": driver}, "exp.toml: [fleet]")
    assert message in str(err.value)


@pytest.mark.sumo
def test_without_driver_the_vtype_keeps_sumo_defaults(tmp_path):
    spec = tmp_path / "speed_step.toml"
    spec.write_text(SPEED_STEP_SPEC)
    scenario = build_scenario(spec, {"n_trucks": 1, "classes": {"rigid_6t": 1}}, 1, tmp_path / "net")
    assert " accel=" not in scenario.route_file.read_text()
    assert all(e.driver is None for e in read_fleet(scenario.route_file).values())


@pytest.mark.sumo
def test_sumo_drives_with_the_written_accel_and_decel(tmp_path):
    spec = tmp_path / "speed_step.toml"
    spec.write_text(SPEED_STEP_SPEC)
    driver = {"accel_mps2": 0.25, "decel_mps2": 1.75}
    fleet = {"n_trucks": 1, "classes": {"rigid_6t": 1}, "driver": driver}
    scenario = build_scenario(spec, fleet, 1, tmp_path / "net")
    (entry,) = read_fleet(scenario.route_file).values()
    assert entry.driver == DriverSpec(0.25, 1.75)

    libsumo.start(["sumo", "-c", str(scenario.sumocfg_file), "--step-length", "0.1", "--no-warnings", "true"])
    try:
        vtype = f"vt_{entry.truck_id}"
        assert libsumo.vehicletype.getAccel(vtype) == pytest.approx(0.25)
        assert libsumo.vehicletype.getDecel(vtype) == pytest.approx(1.75)
        libsumo.vehicletype.setImperfection(vtype, 0.0)
        speeds = []
        for _ in range(900):
            libsumo.simulationStep()
            if entry.vehicle_id in libsumo.vehicle.getIDList():
                speeds.append(libsumo.vehicle.getSpeed(entry.vehicle_id))
    finally:
        libsumo.close()
    accel = np.diff(speeds) / 0.1
    # Never faster than the driver's wish, and all of the speed gain at exactly that rate.
    assert accel.max() == pytest.approx(0.25, abs=1e-6)
    gain = speeds[-1] - speeds[0]
    assert gain > 5.0
    assert np.sum(np.abs(accel - 0.25) < 1e-6) * 0.25 * 0.1 == pytest.approx(gain, abs=0.26)
