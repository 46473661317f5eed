"""Plant wheel power against SUMO's own energy model, with the plant in the loop (real libsumo)."""

from __future__ import annotations

import math
from pathlib import Path

import libsumo
import numpy as np
import pytest

from runner.truck.energy import ENERGY_EMISSION_CLASS, traction_force_from_sumo_N, wheel_power_from_sumo_W
from sumo_net.fleet import SUMO_ENERGY_AIR_DENSITY, energy_params
from estimators.vehicle_dynamics import GRAVITY
from runner.truck.plant import TruckPlant
from sumo_net.trucks import TRACTOR_40T, TruckClass

DT = 0.1


def write_scenario(directory: Path, net: Path, truck: TruckClass, load_kg: float, max_speed_mps: float) -> Path:
    """Route file with one truck whose vType carries the energy model configured like the plant."""
    params = "".join(f'    <param key="{k}" value="{v}"/>\n' for k, v in energy_params(truck).items())
    (directory / "truck.rou.xml").write_text(
        "<routes>\n"
        f'  <vType id="truck" vClass="truck" emissionClass="{ENERGY_EMISSION_CLASS}" '
        f'mass="{truck.mass_kg(load_kg)}" length="{truck.length_m}" accel="1.0" decel="4.5" '
        f'sigma="0" speedFactor="1" maxSpeed="{max_speed_mps}">\n{params}  </vType>\n'
        '  <vehicle id="t0" type="truck" depart="0" departSpeed="3" departPos="5">\n'
        '    <route edges="climb"/>\n  </vehicle>\n</routes>\n')
    cfg = directory / "truck.sumocfg"
    cfg.write_text(
        "<configuration>\n"
        f'  <input><net-file value="{net}"/><route-files value="{directory / "truck.rou.xml"}"/></input>\n'
        f'  <time><step-length value="{DT}"/></time>\n'
        '  <report><no-step-log value="true"/><no-warnings value="true"/></report>\n'
        "</configuration>\n")
    return cfg


def drive_with_plant(cfg: Path, truck: TruckClass, load_kg: float, steps: int, target_mps: float):
    """Run SUMO with the plant in the loop; per step the plant's and SUMO's wheel power and speeds.

    The driver asks for 1 m/s² up to ``target_mps`` (under a standing ``setSpeed`` SUMO's
    ``getSpeedWithoutTraCI`` only echoes the commanded speed, so it cannot be the wish here).
    """
    plant = TruckPlant(1)
    active = np.ones(1, dtype=bool)
    records = []
    libsumo.start(["sumo", "-c", str(cfg)])
    try:
        libsumo.simulationStep()
        plant.assign(np.array([0]), [truck], np.array([load_kg]), np.array([libsumo.vehicle.getSpeed("t0")]))
        for _ in range(steps):
            wish = np.minimum(plant.speed_mps_ + 1.0 * DT, target_mps)
            slope = np.radians([libsumo.vehicle.getSlope("t0")])
            v_start = float(plant.speed_mps_[0])
            state = plant.step(DT, active, wish, slope)[0]
            libsumo.vehicle.setSpeed("t0", float(state.speed_mps[0]))
            libsumo.simulationStep()
            # SUMO's vType has no rotating mass (it depends on the gear): add (m_eq − m)·a·v̄ to its power
            rotating = (state.inertial_mass_kg[0] - state.mass_kg[0]) * state.accel_mps2[0] * 0.5 * (
                v_start + state.speed_mps[0])
            records.append((state.wheel_power_W[0], libsumo.vehicle.getElectricityConsumption("t0"),
                            state.speed_mps[0], libsumo.vehicle.getSpeed("t0"), slope[0], state.shifting[0],
                            rotating))
    finally:
        libsumo.close()
    return np.array(records, dtype=float).T


@pytest.fixture(scope="module")
def climb_run(straight_grade_net, tmp_path_factory):
    """A loaded 40 t tractor accelerating from 3 m/s towards 20 m/s up a 4 % grade for 150 s."""
    net = straight_grade_net(0.04, 4000.0)
    cfg = write_scenario(tmp_path_factory.mktemp("energy"), net, TRACTOR_40T, 24000.0, 20.0)
    return drive_with_plant(cfg, TRACTOR_40T, 24000.0, 1500, 20.0)


@pytest.mark.sumo
def test_sumo_follows_the_plant_speed_and_sees_the_grade(climb_run):
    _, _, v_plant, v_sumo, slope, shifting, _ = climb_run
    np.testing.assert_allclose(v_sumo, v_plant, atol=1e-9)
    np.testing.assert_allclose(slope, math.atan(0.04), atol=1e-6)
    assert shifting.sum() >= 20, "the run must include gear shifts (traction interruptions)"
    assert v_plant[-1] > 15.0


@pytest.mark.sumo
def test_plant_wheel_power_matches_sumo_energy_model_within_2_percent(climb_run):
    p_plant, consumption, v_plant, _, _, shifting, rotating = climb_run
    p_sumo = wheel_power_from_sumo_W(consumption) + rotating
    driving = np.abs(p_sumo) > 20e3
    assert driving.sum() > 1000
    rel = np.abs(p_plant[driving] - p_sumo[driving]) / np.abs(p_sumo[driving])
    assert rel.max() < 0.02, f"worst step differs by {rel.max():.2%}"
    energy_plant, energy_sumo = p_plant.sum() * DT, p_sumo.sum() * DT
    assert abs(energy_plant - energy_sumo) / abs(energy_sumo) < 0.02


@pytest.mark.sumo
def test_during_a_shift_both_models_see_only_the_resistances(climb_run):
    """Traction interrupted: net wheel power is zero for the plant, SUMO's kinetic term cancels its
    resistance terms (the truck decelerates by exactly the resistances)."""
    p_plant, consumption, _, _, _, shifting, rotating = climb_run
    inside = shifting.astype(bool)
    np.testing.assert_allclose(p_plant[inside], 0.0, atol=1e-6)
    p_sumo = wheel_power_from_sumo_W(consumption) + rotating
    assert np.abs(p_sumo[inside]).max() < 0.02 * np.abs(p_sumo).max()


def test_energy_params_reproduce_the_plant_drag_and_leave_the_rotating_mass_to_the_plant():
    params = energy_params(TRACTOR_40T)
    drag_sumo = 0.5 * SUMO_ENERGY_AIR_DENSITY * float(params["frontSurfaceArea"]) * float(params["airDragCoefficient"])
    assert drag_sumo == pytest.approx(0.5 * TRACTOR_40T.drag_area_m2 * TRACTOR_40T.air_density_kgpm3, rel=1e-12)
    assert float(params["rotatingMass"]) == 0.0
    assert float(params["radialDragCoefficient"]) == 0.0
    assert float(params["propulsionEfficiency"]) == float(params["recuperationEfficiency"]) == 1.0


def test_traction_force_from_sumo_divides_by_speed_and_blanks_crawl():
    force = traction_force_from_sumo_N(np.array([10.0, 10.0]), np.array([20.0, 0.1]))
    assert force[0] == pytest.approx(10.0 * 3600.0 / 20.0)
    assert np.isnan(force[1])
    assert GRAVITY == 9.80665


@pytest.mark.sumo
def test_run_option_records_sumo_wheel_power_matching_the_plant_on_straights(tmp_path):
    """``[run] sumo_energy``: on the default network, off curves (no cornering drag, which
    SUMO's model lacks) and with the gear's rotating mass added to SUMO's translating one,
    SUMO's energy model and the plant agree within 2 % every step."""
    from analysis.rundir import read_steps, true_column
    from runner.experiment.schema import parse_experiment
    from runner.execute.run import run_experiment

    doc = {"name": "energy", "seed": 2, "run": {"duration_s": 90.0, "sumo_energy": True},
           "fleet": {"n_trucks": 3}, "estimators": [{"name": "mffrls", "kind": "mffrls"}]}
    run_experiment(parse_experiment(doc, "energy.toml", tmp_path), tmp_path / "run", progress=False)
    steps = read_steps(tmp_path / "run")
    truth = {name: steps[true_column(name)] for name in (
        "wheel_power_W", "sumo_wheel_power_W", "speed_mps", "brake", "shifting", "cornering_drag_N", "accel_mps2",
        "inertial_mass_kg", "mass_kg")}
    accel, speed = truth["accel_mps2"], truth["speed_mps"]
    rotating = (truth["inertial_mass_kg"] - truth["mass_kg"]) * accel * (speed - 0.5 * accel * 0.1)
    plant, sumo = truth["wheel_power_W"], truth["sumo_wheel_power_W"] + rotating
    pulling = (truth["speed_mps"] > 3) & ~truth["brake"] & ~truth["shifting"] & (plant.abs() > 20e3)
    straight = pulling & (truth["cornering_drag_N"].abs() < 1.0)
    assert straight.sum() > 1000
    relative = ((sumo - plant) / plant.abs())[straight]
    assert relative.abs().max() < 0.02
    assert sumo[straight].sum() == pytest.approx(plant[straight].sum(), rel=2e-3)
