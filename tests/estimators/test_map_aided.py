"""The map-aided kinds (estimators.registry.MAP_AIDED) on synthetic logs with and without a grade map.

The map is the log's true slope with a stated std of 0.1° (``map_grade_rad``,
``map_grade_std_rad``).  Checked: the conformance kit; off the map each kind
is its plain twin bit for bit; with the map the slope error falls, the
accelerometer offset becomes observable and a CAN-only truck's mass
regression on the map's grade converges where the flat-road one is biased.
"""

from __future__ import annotations

import numpy as np
import pytest

from estimators.presets import PRESETS, preset_params, presets_of
from estimators.registry import MAP_AIDED, REGISTRY, create, installed_kind_names
from estimators.synthetic import SyntheticLog, coupled_log
from estimators.testing import check_estimator

#: Steps left out of the error (the filters' start), 30 s at 10 Hz.
SETTLED = slice(300, None)


def with_map(log: SyntheticLog, std_deg: float = 0.1) -> SyntheticLog:
    log.signals["map_grade_rad"] = log.truth["slope_rad"].copy()
    log.signals["map_grade_std_rad"] = np.full_like(log.truth["slope_rad"], np.radians(std_deg))
    return log


def can_only(log: SyntheticLog) -> SyntheticLog:
    log.signals["accel_long_mps2"] = np.full_like(log.signals["accel_long_mps2"], np.nan)
    return log


def run(kind: str, log: SyntheticLog, preset: str | None = None) -> dict[str, np.ndarray]:
    estimator = create(kind, **(preset_params(kind, preset) if preset else {})).bind(log.vehicle)
    outputs = [estimator.step(frame, log.vehicle.mass_true_kg) for frame in log.frames()]
    return {name: np.array([out[name] for out in outputs]) for name in outputs[0]}


@pytest.mark.parametrize("kind", list(MAP_AIDED))
def test_every_map_aided_kind_passes_the_conformance_kit(kind):
    cls, defaults = MAP_AIDED[kind]
    assert "hyperparameters" in check_estimator(cls, defaults)


def test_map_aided_kinds_are_built_in_but_not_every_kind():
    assert not set(MAP_AIDED) & set(REGISTRY) and not set(MAP_AIDED) & set(PRESETS["tuned"])
    assert installed_kind_names()[:len(REGISTRY) + len(MAP_AIDED)] == [*REGISTRY, *MAP_AIDED]
    assert presets_of("imm_ckf_map") == {"paper": MAP_AIDED["imm_ckf_map"][1], "tuned": PRESETS["tuned"]["imm_ckf"]}
    assert sorted(presets_of("mffrls_map_grade")) == ["paper"]


@pytest.mark.parametrize(("kind", "twin", "preset"), [("ckf_kinematic_map", "ckf_kinematic", "tuned"),
                                                      ("imm_ckf_map", "imm_ckf", "tuned"),
                                                      ("ckf_dynamic_map", "ckf_dynamic", None),
                                                      ("mffrls_map_offset", "mffrls", None)])
def test_off_the_map_a_kind_is_its_plain_twin(kind, twin, preset):
    log = coupled_log(n=3, duration_s=60.0, seed=2, accel_offset_mps2=0.05)
    aided, plain = run(kind, log, preset), run(twin, log, preset)
    shared = set(plain) & set(aided)
    assert {"updated"} < shared
    for name in shared:
        np.testing.assert_array_equal(aided[name], plain[name], err_msg=name)


@pytest.mark.parametrize("kind", ["ckf_kinematic", "imm_ckf"])
def test_the_map_prior_cuts_the_slope_error_of_an_offset_accelerometer(kind):
    """a = v̇ + g sin β + 0.05 m/s² (0.29° of slope): with the map the RMSE falls below half and the bias below 0.05°."""
    errors = {}
    for name, log in (("plain", coupled_log(n=4, duration_s=300.0, seed=1, accel_offset_mps2=0.05)),
                      ("map", with_map(coupled_log(n=4, duration_s=300.0, seed=1, accel_offset_mps2=0.05)))):
        out = run(kind if name == "plain" else f"{kind}_map", log, "tuned")
        errors[name] = np.degrees(out["slope_rad"] - log.truth["slope_rad"])[SETTLED]
    rmse = {name: float(np.sqrt(np.mean(e**2))) for name, e in errors.items()}
    assert rmse["map"] < 0.5 * rmse["plain"]
    assert abs(errors["map"].mean()) < 0.05 < abs(errors["plain"].mean())


def test_the_accelerometer_offset_is_observable_against_the_map():
    log = with_map(coupled_log(n=4, duration_s=300.0, seed=1, accel_offset_mps2=0.05))
    mass = log.vehicle.mass_true_kg
    aided, plain = run("mffrls_map_offset", log), run("mffrls", log)
    np.testing.assert_allclose(aided["offset_mps2"][-1], 0.05, atol=0.003)   # the drawn offset
    aided_error = np.abs(aided["mass_kg"][-1] - mass) / mass
    plain_error = np.abs(plain["mass_kg"][-1] - mass) / mass
    assert np.all(aided_error < 0.01) and np.all(plain_error > 0.02)


def test_a_can_only_truck_regresses_mass_on_the_maps_grade():
    """No accelerometer: on the map's grade the mass is within 2 %, on a flat-road assumption > 10 % off."""
    mass = coupled_log(n=4).vehicle.mass_true_kg
    flat = run("mffrls_map_grade", can_only(coupled_log(n=4, duration_s=300.0, seed=1)))
    mapped = run("mffrls_map_grade", can_only(with_map(coupled_log(n=4, duration_s=300.0, seed=1))))
    assert np.all(np.abs(mapped["mass_kg"][-1] - mass) / mass < 0.02)
    assert np.all(np.abs(flat["mass_kg"][-1] - mass) / mass > 0.10)


def test_without_its_own_inputs_a_slope_filter_follows_the_map():
    """CAN only and no yaw rate or steering: the dynamic filter never predicts; with the map it still follows the
    map's grade (within 0.1° of the truth here) instead of freezing on the first segments' information."""
    log = can_only(with_map(coupled_log(n=2, duration_s=120.0, seed=1)))
    for name in ("yaw_rate_radps", "steering_angle_rad"):
        log.signals[name] = np.full_like(log.signals[name], np.nan)
    plain, aided = run("ckf_dynamic", log, "tuned"), run("ckf_dynamic_map", log, "tuned")
    assert not plain["updated"].any() and np.all(plain["slope_rad"] == 0.0)
    error = np.degrees(aided["slope_rad"] - log.truth["slope_rad"])[SETTLED]
    assert np.sqrt(np.mean(error**2)) < 0.1
