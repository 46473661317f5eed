"""FrameFeatures: the shared per-step inputs match their closed forms, are computed once per bank step,
and a bank that shares them gives every variant exactly what the variant computes on its own."""

import numpy as np
import pytest

from estimators.bank import TRUE_MASS, EstimatorBank, VariantSpec, default_variants
from estimators.base import GRAVITY
from estimators.features import FrameFeatures
from estimators.frame import Frame, VehicleParams
from estimators.registry import create
from estimators.synthetic import coupled_log


def _two_trucks() -> tuple[Frame, VehicleParams]:
    vehicle = VehicleParams(final_drive=np.array([4.1, 3.7]), driveline_efficiency=np.array([0.92, 0.9]),
                            wheel_radius_m=np.array([0.6, 0.52]), drag_area_m2=np.array([5.6, 4.0]),
                            air_density_kgpm3=np.array([1.2, 1.25]), rolling_resistance=np.array([0.0065, 0.008]),
                            mass_true_kg=np.array([20000.0, 8000.0]), wheelbase_m=np.array([4.2, 3.8]),
                            cog_to_front_axle_m=np.array([1.5, 1.2]), cornering_coefficient=np.array([9.0, 11.0]))
    frame = Frame(t_s=1.0, dt_s=0.1, active=np.array([True, True]), engine_torque_Nm=np.array([800.0, np.nan]),
                  engine_speed_rpm=np.array([1400.0, 1500.0]), gear_ratio=np.array([2.5, 3.0]),
                  wheel_speed_mps=np.array([12.0, 2.0]), accel_long_mps2=np.array([0.3, -0.2]),
                  yaw_rate_radps=np.array([0.05, -0.1]), steering_angle_rad=np.array([0.02, -0.04]),
                  brake=np.array([False, True]), shifting=np.array([False, False]))
    return frame, vehicle


def test_features_equal_the_force_balance_and_single_track_closed_forms():
    frame, veh = _two_trucks()
    features = FrameFeatures(frame, veh, previous_speed_mps=np.array([11.9, np.nan]))
    # truck 0 by hand: F_t = T i_g i_0 η / r_e, drag ½ ρ C_dA v², l_r = L − l_f
    traction = 800.0 * 2.5 * 4.1 * 0.92 / 0.6
    drag = 0.5 * 1.2 * 5.6 * 12.0**2
    l_rear = 4.2 - 1.5
    lateral_speed = 0.05 * (l_rear - 12.0**2 / (9.0 * GRAVITY))
    np.testing.assert_allclose(features.traction_force_N[0], traction, rtol=1e-14)
    np.testing.assert_allclose(features.regression_force_N[0], traction - drag, rtol=1e-14)
    np.testing.assert_allclose(features.excitation_mps2, [0.3 + 0.0065 * GRAVITY, -0.2 + 0.008 * GRAVITY], rtol=1e-14)
    np.testing.assert_allclose(features.speed_rate_mps2[0], (12.0 - 11.9) / 0.1, rtol=1e-12)
    np.testing.assert_allclose(features.yaw_coupling_mps2[0], lateral_speed * 0.05, rtol=1e-14)
    np.testing.assert_allclose(features.cornering_drag_per_mass_mps2[0], 12.0 * 0.05 * l_rear / 4.2 * np.sin(0.02),
                               rtol=1e-14)
    np.testing.assert_allclose(features.aero_coefficient, [0.5 * 1.2 * 5.6, 0.5 * 1.25 * 4.0], rtol=1e-15)
    # truck 1: torque missing, no previous speed, braking below 3 m/s
    assert np.isnan(features.regression_force_N[1]) and np.isnan(features.speed_rate_mps2[1])
    np.testing.assert_array_equal(features.regression_present, [True, False])
    np.testing.assert_array_equal(features.measurement_present, [True, False])
    np.testing.assert_array_equal(features.traction_known, [True, False])
    np.testing.assert_array_equal(features.motion_gate(3.0, True, True), [True, False])
    np.testing.assert_array_equal(features.motion_gate(1.0, False, True), [True, True])
    np.testing.assert_array_equal(features.motion_gate(1.0, True, True), [True, False])


def test_a_feature_is_computed_once_and_the_difference_needs_a_previous_speed():
    frame, veh = _two_trucks()
    features = FrameFeatures(frame, veh)
    assert features.regression_force_N is features.regression_force_N
    assert features.motion_gate(3.0, True, True) is features.motion_gate(3.0, True, True)
    with pytest.raises(ValueError, match="previous_speed_mps"):
        _ = features.speed_rate_mps2


def test_the_bank_computes_the_tractive_force_once_per_step(monkeypatch):
    log = coupled_log(n=3, duration_s=2.0)
    bank = EstimatorBank.default().bind(log.vehicle)
    calls = []
    original = VehicleParams.tractive_force
    monkeypatch.setattr(VehicleParams, "tractive_force", lambda self, *a: calls.append(1) or original(self, *a))
    for frame in log.frames():
        bank.step(frame)
    assert len(calls) == log.n_steps  # before the shared features: 7 per step (4 mass + 3 dynamic variants)


def _messy_frames(log):
    """The log's frames with a wheel-speed dropout, an empty slot for a while and braking."""
    frames = [log.frame(k) for k in range(log.n_steps)]
    for k, frame in enumerate(frames):
        if 50 <= k < 56:
            frame.wheel_speed_mps[0] = np.nan
        if 100 <= k < 130:
            frame.active[2] = False
        if 200 <= k < 240:
            frame.brake[3] = True
    return frames


def test_a_bank_gives_every_variant_what_it_computes_alone():
    log = coupled_log(n=4, duration_s=40.0, seed=2)
    variants = [
        *default_variants(),
        VariantSpec("mffrls_sign", "mffrls", {"require_sign_agreement": True, "min_speed_mps": 5.0}),
        VariantSpec("ckf_dynamic_true", "ckf_dynamic", mass_source=TRUE_MASS),
        VariantSpec("imm_offset_mass", "imm_ckf", mass_source="mffrls_offset"),
    ]
    bank = EstimatorBank(variants).bind(log.vehicle)
    alone = {v.name: create(v.kind, **v.params).bind(log.vehicle) for v in bank.variants}
    sources = {v.name: v.mass_source for v in bank.variants}
    for k, frame in enumerate(_messy_frames(log)):
        if k == 150:  # a new truck in slot 1
            bank.reset(np.array([1]))
            for est in alone.values():
                est.reset(np.array([1]))
        shared = bank.step(frame)
        own = {}
        for name in bank.estimators_:  # mass variants first, as the bank steps them
            est = alone[name]
            mass = None
            if est.needs_mass:
                mass = log.vehicle.mass_true_kg if sources[name] == TRUE_MASS else own[sources[name]]["mass_kg"]
            own[name] = est.step(frame, mass)
            for output, values in own[name].items():
                np.testing.assert_array_equal(shared[name][output], values, err_msg=f"{name}.{output} step {k}")
        # the bank's previous wheel speed is the one every differentiating variant keeps for itself
        for name, est in bank.estimators_.items():
            if hasattr(est, "prev_speed_"):
                np.testing.assert_array_equal(est.prev_speed_, bank.previous_speed_, err_msg=f"{name} step {k}")
