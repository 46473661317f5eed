"""ShiftMass (mass from shifts and throttle steps, no accelerometer): the scalar twin step for step, closed-form
convergence on a shifting truck with known mass, pickling mid-block, one-line hyperparameter errors (its
conformance: tests/estimators/test_conformance.py)."""

import pickle

import numpy as np
import pytest

from estimators.frame import VEHICLE_FIELDS, VehicleParams
from estimators.mass import ShiftMass
from estimators.reference.transient_loop import ScalarShiftMass
from estimators.registry import create
from estimators.synthetic import SyntheticLog
from estimators.vehicle_dynamics import GRAVITY, aero_drag, rotating_mass

MASSES = np.array([7000.0, 15000.0, 25000.0, 40000.0])
#: Gear ratios the synthetic truck alternates between: a pull in the lower gear, engine braking in the higher.
PULL_RATIO, COAST_RATIO = 5.0, 3.8
PULL_S, COAST_S, SHIFT_S = 5.0, 4.0, 1.0


def _vehicle(masses: np.ndarray) -> VehicleParams:
    const = lambda x: np.full(masses.size, float(x))  # noqa: E731
    return VehicleParams(final_drive=const(3.0), driveline_efficiency=const(0.93), wheel_radius_m=const(0.5),
                         drag_area_m2=const(5.5), air_density_kgpm3=const(1.2), rolling_resistance=const(0.006),
                         mass_true_kg=masses.copy(), engine_inertia_kgm2=const(3.0), gearbox_inertia_kgm2=const(0.2),
                         wheel_inertia_kgm2=const(170.0))


def shifting_log(duration_s: float = 120.0, slope=lambda t: 0.03 + 0.0 * t, speed_noise_std: float = 0.0,
                 torque_noise_rel: float = 0.0, seed: int = 0) -> SyntheticLog:
    """A CAN-only log of trucks that pull (torque ∝ m) in one gear, shift for 1 s, coast on the engine brake in
    the next, shift back, ...; the speed from the plant's backward-Euler balance with m + m_rot(i_g), the
    engine decoupled while shifting, so the torque balance of ShiftMass holds exactly without noise."""
    veh, dt = _vehicle(MASSES), 0.1
    n_steps, n = round(duration_s / dt), MASSES.size
    period = PULL_S + SHIFT_S + COAST_S + SHIFT_S
    rng = np.random.default_rng(seed)
    per_torque = veh.final_drive * veh.driveline_efficiency / veh.wheel_radius_m
    keys = ("engine_torque_Nm", "engine_speed_rpm", "gear_ratio", "wheel_speed_mps", "shifting")
    sig = {name: np.zeros((n_steps, n), dtype=bool if name == "shifting" else float) for name in keys}
    v = np.full(n, 14.0)
    for k in range(n_steps):
        t = k * dt
        phase = t % period
        shifting = (PULL_S <= phase < PULL_S + SHIFT_S) or phase >= period - SHIFT_S
        ratio = PULL_RATIO if phase < PULL_S or phase >= period - SHIFT_S else COAST_RATIO
        torque = np.zeros(n) if shifting else (MASSES / 25.0 if ratio == PULL_RATIO else np.full(n, -120.0))
        m_rot = rotating_mass(ratio, veh.final_drive, veh.driveline_efficiency, veh.wheel_radius_m,
                              veh.engine_inertia_kgm2, veh.gearbox_inertia_kgm2, veh.wheel_inertia_kgm2,
                              engine_coupled=not shifting)
        beta = slope(t)
        resist = MASSES * GRAVITY * (veh.rolling_resistance * np.cos(beta) + np.sin(beta))
        v_new = v.copy()
        for _ in range(4):  # backward Euler: drag at the end-of-step speed
            v_new = v + dt * (torque * ratio * per_torque - aero_drag(veh.aero_coefficient, v_new) - resist) / (
                MASSES + m_rot)
        v = v_new
        sig["engine_torque_Nm"][k] = torque * (1.0 + torque_noise_rel * rng.standard_normal(n))
        sig["gear_ratio"][k] = np.nan if shifting else ratio
        sig["engine_speed_rpm"][k] = v / veh.wheel_radius_m * ratio * veh.final_drive * 60.0 / (2.0 * np.pi)
        sig["wheel_speed_mps"][k] = v + speed_noise_std * rng.standard_normal(n)
        sig["shifting"][k] = shifting
    nan = np.full((n_steps, n), np.nan)
    sig.update(active=np.ones((n_steps, n), bool), brake=np.zeros((n_steps, n), bool), accel_long_mps2=nan,
               yaw_rate_radps=nan, steering_angle_rad=nan)
    return SyntheticLog(dt, veh, sig, {})


@pytest.mark.parametrize("slope", [lambda t: 0.03 + 0.0 * t, lambda t: -0.02 + 0.0004 * t],
                         ids=["constant_grade", "grade_ramp"])
def test_noise_free_shifts_give_the_mass(slope):
    """Constant grade, or one that changes linearly in time: the differences cancel it, the estimate is exact."""
    log = shifting_log(slope=slope)
    est = ShiftMass(wheel_speed_std_mps=1e-4, force_std_N=1.0).bind(log.vehicle)
    counted = 0
    for frame in log.frames():
        out = est.step(frame)
        counted += int(out["updated"].sum())
    assert counted >= 4 * 30
    np.testing.assert_allclose(out["mass_kg"], MASSES, rtol=1e-5)
    assert np.all(np.sqrt(out["mass_var_kg2"]) < 0.01 * MASSES)


def test_noisy_shifts_converge_within_three_percent():
    """Wheel speed noise 0.02 m/s and 1.5 % torque noise: within 3 % after 2 min, NaN before the first events."""
    log = shifting_log(duration_s=120.0, speed_noise_std=0.02, torque_noise_rel=0.015, seed=3)
    est = create("shift_mass").bind(log.vehicle)
    first = est.step(log.frame(0))
    assert np.all(np.isnan(first["mass_kg"])) and not first["updated"].any()
    for frame in log.frames():
        out = est.step(frame)
    np.testing.assert_allclose(out["mass_kg"], MASSES, rtol=0.03)


def test_batched_filter_equals_scalar_loop():
    log = shifting_log(duration_s=90.0, speed_noise_std=0.02, torque_noise_rel=0.015, seed=5)
    log.signals["wheel_speed_mps"][200:205, 1] = np.nan        # a chain break
    log.signals["active"][300:320, 2] = False                  # an inactive stretch
    log.signals["engine_speed_rpm"][400:420, 3] *= 0.7         # a slipping clutch
    est = create("shift_mass").bind(log.vehicle)
    rows = [{f: float(getattr(log.vehicle, f)[i]) for f in VEHICLE_FIELDS} for i in range(log.vehicle.n_slots)]
    twins = [ScalarShiftMass(est.get_params()) for _ in rows]
    n_updates = n_reported = n_withheld = 0
    for k in range(log.n_steps):
        frame = log.frame(k)
        out = est.step(frame)
        for i, twin in enumerate(twins):
            assert out["updated"][i] == twin.step(frame, i, rows[i]), (k, i)
            assert out["mass_kg"][i] == pytest.approx(twin.mass, rel=1e-9, nan_ok=True), (k, i)
            assert out["mass_withheld"][i] == (not twin.supported()) == np.isnan(out["mass_kg"][i]), (k, i)
            assert est.moment_[i] / est.info_[i] == pytest.approx(twin.moment / twin.info, rel=1e-9), (k, i)
        n_updates += int(out["updated"].sum())
        n_reported += int(np.isfinite(out["mass_kg"]).sum())
        n_withheld += int(out["mass_withheld"].sum())
    assert n_updates > 40 and n_reported > 0 and n_withheld > 0


def test_pickled_mid_block_continues_bit_identically():
    log = shifting_log(duration_s=60.0, speed_noise_std=0.02, seed=1)
    est = create("shift_mass").bind(log.vehicle)
    frames = list(log.frames())
    for frame in frames[:257]:                                  # inside a block, events already counted
        est.step(frame)
    assert np.all(est.n_ > 0) and np.all(est.events_ > 0)
    twin = pickle.loads(pickle.dumps(est))
    for frame in frames[257:]:
        a, b = est.step(frame), twin.step(frame)
        for name in a:
            assert np.array_equal(a[name], b[name], equal_nan=True), name


@pytest.mark.parametrize("name, value", [("block_s", 0.0), ("shift_edge_s", -0.1), ("min_snr", -1.0),
                                         ("wheel_speed_std_mps", 0.0), ("force_std_N", -1.0), ("huber_k", 0.0),
                                         ("min_events", 0), ("min_events", 2.5), ("max_relative_std", 0.0),
                                         ("max_clutch_slip", 0.0), ("min_speed_mps", -1.0),
                                         ("initial_mass_kg", 0.0), ("mass_bounds_kg", (30000.0, 10000.0))])
def test_bad_hyperparameters_give_one_line_naming_them(name, value):
    with pytest.raises(ValueError) as err:
        create("shift_mass", **{name: value})
    message = str(err.value)
    assert "\n" not in message and f"{name}=" in message and "ShiftMass" in message
