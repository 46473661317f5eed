"""The compiled kernels equal the numpy reference bit for bit, live (per step, variants stacked) and over rows."""

import pickle
import warnings

import numpy as np
import pytest

import estimators.kernels as kernels
from estimators.bank import EstimatorBank, VariantSpec, default_variants, preset_variants
from estimators.frame import FLAGS, SIGNALS, VEHICLE_FIELDS
from estimators.kernels import using
from estimators.kernels.families import FAMILY_OF
from estimators.kernels.plan import KernelPlan
from estimators.mass import MFFRLS
from estimators.presets import TUNED_IMM, TUNED_SLOPE
from estimators.registry import REGISTRY, create
from estimators.slope import CKFDynamic, KinematicModel
from estimators.synthetic import coupled_log
from runner.logs.frames import FrameStepper

from test_shift_mass import shifting_log

#: Variants that reach every branch: quick monitor resets, spectral Q, no compensator, the true mass,
#: a second Q for the IMM's dynamic model, the sign gate, tight bounds, an offset switch that flips late.
EXTRA_VARIANTS = [
    VariantSpec("ckf_dyn_quick", "ckf_dynamic", {**TUNED_SLOPE, "reset_after_s": 0.3}),
    VariantSpec("ekf_kin_quick", "ekf_kinematic", {**TUNED_SLOPE, "reset_after_s": 0.3}),
    VariantSpec("ekf_dyn_second", "ekf_dynamic", {"process_noise_basis": "second", "compensator_weight": None}, "true"),
    VariantSpec("imm_quick", "imm_ckf", {**TUNED_IMM, "reset_after_s": 0.3, "dynamic_process_noise": (3e-2, 1e-4)}),
    VariantSpec("imm_uncompensated", "imm_ckf", {"compensator_weight": None, "process_noise_basis": "second"}),
    VariantSpec("mffrls_sign", "mffrls", {"require_sign_agreement": True, "mass_bounds_kg": (7000.0, 9000.0),
                                          "initial_mass_kg": 8000.0}),
    VariantSpec("ffrls_ungated", "ffrls", {"gate_brake": False, "gate_shifting": False, "min_excitation_mps2": 0.0}),
    VariantSpec("offset_late", "mffrls_offset", {"offset_min_samples": 300.0, "require_sign_agreement": True}),
    VariantSpec("rls_mf_fast", "rls_mf", {"forgetting_mass": 0.99, "gate_brake": False}),
    VariantSpec("scaled_sign", "mffrls_scaled", {"require_sign_agreement": True, "huber_k": 0.5}),
    VariantSpec("offset_scaled_late", "mffrls_offset_scaled", {"offset_min_samples": 300.0, "scale_forgetting": 0.9}),
    VariantSpec("excited_ungated", "mffrls_excited", {"gate_brake": False, "highpass_time_constant_s": 2.0,
                                                      "require_sign_agreement": True}),
    VariantSpec("joint_strict", "joint_ekf", {"support_ratio": 0.05, "gate": (2.0, 2.0)}),
    VariantSpec("joint_wide_gain", "joint_ekf_calibrated", {"gain_limit": 0.9}),
]
VARIANTS = default_variants() + preset_variants("tuned") + EXTRA_VARIANTS
#: The variants whose kinds have kernels (the others run their numpy step inside a compiled bank).
COMPILED_VARIANTS = [v for v in VARIANTS if REGISTRY[v.kind][0] in FAMILY_OF]


def _realistic_log(n=6, duration_s=80.0, seed=3):
    """A coupled road with dropouts, an empty slot, braking, shifts, a wheel-speed burst, accelerometer
    outliers and offset, and a stuck torque (a fault)."""
    log = coupled_log(n=n, duration_s=duration_s, seed=seed)
    sig = log.signals
    sig["wheel_speed_mps"][50:53, 1] = np.nan
    sig["engine_torque_Nm"][80:85, 2] = np.nan
    sig["engine_torque_Nm"][400:430, 4] = sig["engine_torque_Nm"][400, 4]
    sig["active"][100:110, 3] = False
    sig["brake"][120:135, 0] = True
    sig["shifting"][140:150, 1] = True
    sig["gear_ratio"][140:150, 1] = np.nan
    sig["wheel_speed_mps"][300:320] += 0.3
    sig["accel_long_mps2"][::37] += 0.8
    sig["accel_long_mps2"][::53] -= 0.6
    sig["accel_long_mps2"][:, 5] += 0.05
    sig["accel_long_mps2"][80:83, 2] = np.nan  # no torque, no accelerometer: the joint EKF's blind law
    sig["yaw_rate_radps"][200:230, 3] = np.nan  # the lateral terms assumed
    return log


def _run_bank(backend, variants, log, reset_at=(250, (2, 5)), trip_at=(700, (0, 1))):
    with using(backend):
        bank = EstimatorBank(variants).bind(log.vehicle)
        steps = []
        for k in range(log.n_steps):
            if k == reset_at[0]:
                bank.reset(np.array(reset_at[1]))
            if k == trip_at[0]:
                bank.start_trip(np.array(trip_at[1], dtype=int))
            steps.append(bank.step(log.frame(k)))
    return steps


def _assert_same(reference, compiled):
    assert len(reference) == len(compiled) > 0
    for k, (want, got) in enumerate(zip(reference, compiled)):
        assert list(got) == list(want)
        for name, outputs in want.items():
            assert list(got[name]) == list(outputs)
            for output, values in outputs.items():
                np.testing.assert_array_equal(got[name][output], values, err_msg=f"step {k} {name}.{output}")


@pytest.mark.slow
def test_a_bank_of_every_kind_and_branch_steps_bit_identically_on_both_paths():
    log = _realistic_log()
    reference, compiled = (_run_bank(backend, VARIANTS, log) for backend in ("numpy", "numba"))
    _assert_same(reference, compiled)
    totals = {flag: sum(int(step[name][flag].sum()) for step in compiled for name in step if flag in step[name])
              for flag in ("updated", "gated", "reset")}
    assert totals["updated"] > 10_000 and totals["gated"] > 50 and totals["reset"] > 0  # every branch ran
    offset = [step["offset_late"]["offset_mps2"] for step in compiled]
    assert offset[0][0] == 0.0 and any(np.any(o != 0.0) for o in offset)  # the offset switch flipped
    joint = {output: np.array([step["joint_strict"][output] for step in compiled]) for output in
             ("mass_kg", "slope_rad", "lateral_assumed", "gated")}
    assert np.isnan(joint["mass_kg"]).any() and np.isfinite(joint["mass_kg"]).any()  # support lost and found
    assert joint["lateral_assumed"].any() and joint["gated"].any()


def test_variants_of_a_family_are_stepped_in_one_kernel_call():
    log = _realistic_log(duration_s=45.0)
    bank = EstimatorBank(COMPILED_VARIANTS).bind(log.vehicle)
    plan = KernelPlan(bank.estimators_, {v.name: v.mass_source for v in COMPILED_VARIANTS})
    families = {group.family.name: len(group.names) for group in plan.mass_groups + plan.slope_groups}
    assert families == {"rls": 4, "offset": 2, "rls_scaled": 2, "offset_scaled": 2, "rls_excited": 2, "rls_mf": 2,
                        "shift": 1, "joint": 2, "joint_calibrated": 2, "filter": 11, "imm": 4} and plan.all_compiled
    for group in plan.mass_groups + plan.slope_groups:  # one parameter per documented kernel column
        assert group.params.shape == (len(group.names), len(group.family.columns))


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(REGISTRY))
def test_an_estimator_stepped_alone_is_bit_identical_on_both_paths(kind):
    log = _realistic_log(duration_s=60.0, seed=5)
    mass = log.vehicle.mass_true_kg * 1.02
    runs = {}
    for backend in ("numpy", "numba"):
        with using(backend):
            est = create(kind).bind(log.vehicle)
            runs[backend] = [{kind: est.step(frame, mass)} for frame in log.frames()]
            est.reset(np.array([1]))
            runs[backend] += [{kind: est.step(frame, mass)} for frame in log.frames()]
    _assert_same(runs["numpy"], runs["numba"])


@pytest.mark.slow
def test_a_pickled_compiled_bank_continues_like_the_numpy_one():
    log = _realistic_log(duration_s=45.0)
    frames = list(log.frames())
    with using("numba"):
        bank = EstimatorBank(VARIANTS).bind(log.vehicle)
        for frame in frames[:200]:
            bank.step(frame)
        copy = pickle.loads(pickle.dumps(bank))
        compiled = [copy.step(frame) for frame in frames[200:]]
    with using("numpy"):
        bank = EstimatorBank(VARIANTS).bind(log.vehicle)
        for frame in frames[:200]:
            bank.step(frame)
        reference = [bank.step(frame) for frame in frames[200:]]
    _assert_same(reference, compiled)


def _rows_of(log, trucks_per_slot):
    """Rows (time-major) of a log whose slots are taken in turn by ``trucks_per_slot`` trucks each."""
    n_steps, n_slots = log.n_steps, log.vehicle.n_slots
    t = np.repeat(np.arange(n_steps) * log.dt_s, n_slots)
    slot = np.tile(np.arange(n_slots), n_steps)
    turn = np.minimum(np.repeat(np.arange(n_steps), n_slots) * trucks_per_slot // n_steps, trucks_per_slot - 1)
    truck = slot * trucks_per_slot + turn
    keep = log.signals["active"].reshape(-1)
    signals = {name: log.signals[name].reshape(-1)[keep] for name in SIGNALS + FLAGS if name in log.signals}
    return t[keep], slot[keep], truck[keep], signals


def _series(variants, backend, trucks=None):
    """Every column of a FrameStepper over a realistic log whose 6 slots are taken by 3 trips each (the first
    two of one truck where ``trucks`` says so), fed in two calls split at a step boundary."""
    log = _realistic_log(duration_s=60.0)
    vehicles = {slot * 3 + turn: {f: float(getattr(log.vehicle, f)[slot]) * (1.0 + 0.01 * turn) for f in VEHICLE_FIELDS}
                for slot in range(6) for turn in range(3)}
    t, slot, truck, signals = _rows_of(log, 3)
    halves = np.searchsorted(t, t[len(t) // 2])
    with using(backend):
        stepper = FrameStepper(variants, vehicles, 6, trucks)
        parts = [stepper.step_rows(t[a:b], 0.1, slot[a:b], truck[a:b], {k: v[a:b] for k, v in signals.items()})
                 for a, b in ((0, halves), (halves, len(t)))]
    return {column: np.concatenate([p[column] for p in parts]) for column in parts[0]}, stepper


def _assert_same_columns(reference, compiled):
    assert list(compiled) == list(reference) and len(reference) > 0
    for column, values in reference.items():
        np.testing.assert_array_equal(compiled[column], values, err_msg=column)


@pytest.mark.slow
def test_whole_series_rows_equal_the_frame_by_frame_reference_across_admissions_and_calls():
    reference, _ = _series(COMPILED_VARIANTS, "numpy")
    compiled, stepper = _series(COMPILED_VARIANTS, "numba")
    assert KernelPlan(stepper.bank.estimators_, {}).all_compiled
    _assert_same_columns(reference, compiled)
    assert compiled["imm_ckf.updated"].sum() > 0.8 * len(compiled["imm_ckf.updated"])


class _Squared(MFFRLS):
    """A plugin: MFFRLS with another weight, so it must run its own numpy step."""

    def huber_weight(self, residual):
        return np.minimum(1.0, (self.huber_c / np.maximum(np.abs(residual), 1e-300)) ** 2)


@pytest.mark.slow
def test_a_plugin_subclass_runs_its_numpy_step_inside_a_compiled_bank(monkeypatch):
    monkeypatch.setitem(REGISTRY, "squared", (_Squared, {}))
    variants = [VariantSpec("squared", "squared"), VariantSpec("imm_ckf", "imm_ckf", {}, "squared"),
                VariantSpec("mffrls", "mffrls")]
    log = _realistic_log(duration_s=45.0)
    reference, compiled = (_run_bank(backend, variants, log, reset_at=(100, np.array([1])))
                           for backend in ("numpy", "numba"))
    _assert_same(reference, compiled)
    assert not np.array_equal(compiled[-1]["squared"]["mass_kg"], compiled[-1]["mffrls"]["mass_kg"])


class _PluginFilter(CKFDynamic):
    """A plugin slope filter: a subclass has no kernel, so it runs its numpy step."""


@pytest.mark.slow
def test_plugins_and_kernels_mix_on_the_whole_series_path(monkeypatch):
    """A compiled slope filter on a plugin's mass, a plugin filter on a compiled mass and on the true mass,
    beside every other kind; admissions with resets and trip starts, two calls."""
    monkeypatch.setitem(REGISTRY, "squared", (_Squared, {}))
    monkeypatch.setitem(REGISTRY, "plugin_filter", (_PluginFilter, {}))
    variants = [*VARIANTS, VariantSpec("squared", "squared"), VariantSpec("imm_on_plugin", "imm_ckf", {}, "squared"),
                VariantSpec("plugin_on_mffrls", "plugin_filter", {}, "mffrls"),
                VariantSpec("plugin_on_plugin", "plugin_filter", {}, "squared"),
                VariantSpec("plugin_on_truth", "plugin_filter", {}, "true")]
    trucks = {slot * 3 + turn: f"truck-{slot}-{min(turn, 1)}" for slot in range(6) for turn in range(3)}
    reference, _ = _series(variants, "numpy", trucks)
    compiled, stepper = _series(variants, "numba", trucks)
    assert not KernelPlan(stepper.bank.estimators_, {}).all_compiled
    _assert_same_columns(reference, compiled)
    assert not np.array_equal(compiled["imm_on_plugin.slope_rad"], compiled["imm_ckf.slope_rad"])
    assert compiled["plugin_on_mffrls.updated"].sum() > 0.5 * len(compiled["plugin_on_mffrls.updated"])


def test_a_filter_whose_model_was_swapped_after_bind_runs_its_numpy_step():
    log = _realistic_log(duration_s=45.0)
    est = create("ckf_dynamic").bind(log.vehicle)
    assert KernelPlan({"x": est}, {"x": "true"}).all_compiled
    est.model_ = KinematicModel()
    assert not KernelPlan({"x": est}, {"x": "true"}).all_compiled
    with using("numba"):
        assert kernels.step_alone(est, log.frame(0), log.vehicle.mass_true_kg, None) is None


def test_the_switch_reads_the_environment_and_names_a_bad_value(monkeypatch):
    monkeypatch.setenv(kernels.ENV_VAR, "numpy")
    assert kernels.backend() == "numpy" and not kernels.compiled()
    monkeypatch.setenv(kernels.ENV_VAR, "fortran")
    with pytest.raises(ValueError, match=r"MASSGRADE_KERNELS='fortran' is invalid; expected one of \('numba'"):
        kernels.backend()
    with using("numba"):
        assert kernels.compiled()


def test_without_numba_the_numpy_path_runs_with_one_warning(monkeypatch):
    monkeypatch.setattr(kernels, "_numba", None)
    monkeypatch.setattr(kernels, "_warned", False)
    monkeypatch.setenv(kernels.ENV_VAR, "numba")
    with pytest.warns(RuntimeWarning, match="numba cannot be imported"):
        assert kernels.backend() == "numpy"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert kernels.backend() == "numpy"  # once only
        log = _realistic_log(duration_s=45.0)
        bank = EstimatorBank.default().bind(log.vehicle)
        assert all(bank.step(frame) for frame in log.frames())


def test_the_kernel_cache_follows_the_modules_whose_code_and_constants_the_kernels_compile_in(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    original = kernels._cache_dir()
    assert original.startswith(str(tmp_path))
    read_bytes = type(tmp_path).read_bytes
    for edited in ("gaussian.py", "monitor.py", "base.py", "vehicle_dynamics.py"):
        monkeypatch.setattr(type(tmp_path), "read_bytes",
                            lambda path, name=edited: read_bytes(path) + (b"#" if path.name == name else b""))
        assert kernels._cache_dir() != original, edited


def test_the_calibrated_joint_ekf_learns_the_same_gain_on_both_paths():
    log = _realistic_log(duration_s=50.0)
    log.vehicle.curb_mass_kg[:] = 0.95 * log.vehicle.mass_true_kg  # nearly empty: the trip calibrates
    runs, gains = {}, {}
    for backend in ("numpy", "numba"):
        with using(backend):
            est = create("joint_ekf_calibrated", gain_limit=0.9).bind(log.vehicle)
            runs[backend] = [{"joint": est.step(frame)} for frame in log.frames()]
            est.start_trip(np.arange(6))  # the calibration, numpy on both paths, reads the kernel's state
            runs[backend] += [{"joint": est.step(frame)} for frame in log.frames()]
            gains[backend] = est.torque_gain_.copy()
    _assert_same(runs["numpy"], runs["numba"])
    np.testing.assert_array_equal(gains["numba"], gains["numpy"])
    assert np.any(gains["numba"] != 1.0)


def test_rls_mf_projects_its_grade_onto_the_slope_bound_and_keeps_a_finite_variance_on_both_paths():
    log = coupled_log(n=3, duration_s=40.0, seed=3)
    log.signals["wheel_speed_mps"][200:203, 1] -= 30.0  # a wheel-speed fault would drive θ₂ = sin β beyond 1
    runs = {}
    for backend in ("numpy", "numba"):
        with using(backend), warnings.catch_warnings():
            warnings.simplefilter("error")
            est = create("rls_mf").bind(log.vehicle)
            runs[backend] = [{"rls_mf": est.step(frame)} for frame in log.frames()]
    _assert_same(runs["numpy"], runs["numba"])
    var, slope = (np.array([step["rls_mf"][name] for step in runs["numba"]])
                  for name in ("slope_var_rad2", "slope_rad"))
    assert np.isfinite(var).all() and np.all(var > 0) and np.all(np.abs(slope) <= est.slope_bound_rad * (1 + 1e-12))
    assert np.sum(np.isclose(np.abs(slope[:, 1]), est.slope_bound_rad, rtol=1e-12)) > 0  # the fault reached it
    assert np.all(np.abs(slope[:, [0, 2]]) < 0.5 * est.slope_bound_rad)  # the trucks without it never came near


def test_one_slot_of_the_joint_ekfs_and_the_cubature_filters_steps_bit_identically_on_both_paths():
    """One slot: numpy sums pairs in einsum's contiguous contraction and the cubature moments' matrix-vector product."""
    log = coupled_log(n=1, duration_s=60.0, seed=2)
    log.signals["brake"][200:230, 0] = True
    log.signals["accel_long_mps2"][240:250, 0] = np.nan
    variants = [VariantSpec(kind, kind, {}, "true") for kind in ("joint_ekf", "joint_ekf_calibrated", "ckf_kinematic",
                                                                   "ckf_dynamic", "imm_ckf")]
    reference, compiled = (_run_bank(backend, variants, log, reset_at=(300, (0,)), trip_at=(450, (0,)))
                           for backend in ("numpy", "numba"))
    _assert_same(reference, compiled)
    assert all(sum(int(step[v.name]["updated"][0]) for step in compiled) > 400 for v in variants)


#: The default, and one with shorter blocks, a shift edge of two samples, a strict Huber weight and an early report.
SHIFT_VARIANTS = [VariantSpec("shift_mass", "shift_mass"), VariantSpec("shift_quick", "shift_mass", {
    "block_s": 1.0, "shift_edge_s": 0.2, "huber_k": 0.5, "min_events": 2, "max_relative_std": 0.3})]


def _shifting_log(duration_s=70.0):
    """Noisy shifting trucks: a chain break, an inactive stretch, a slipping clutch, braking, a missing torque."""
    log = shifting_log(duration_s=duration_s, speed_noise_std=0.02, torque_noise_rel=0.015, seed=5)
    log.signals["wheel_speed_mps"][200:205, 1] = np.nan
    log.signals["active"][300:320, 2] = False
    log.signals["engine_speed_rpm"][400:420, 3] *= 0.7
    log.signals["brake"][150:170, 0] = True
    log.signals["engine_torque_Nm"][500:530, 1] = np.nan
    return log


def _run_shift_bank(backend, log, pickle_at=None):
    """Each step's outputs of a :data:`SHIFT_VARIANTS` bank (reset, trip start, pickled at ``pickle_at``) and of a
    ShiftMass alone; the final bank."""
    with using(backend):
        bank = EstimatorBank(SHIFT_VARIANTS).bind(log.vehicle)
        alone = create("shift_mass", block_s=1.2).bind(log.vehicle)
        steps = []
        for k, frame in enumerate(log.frames()):
            if k == 250:
                bank.reset(np.array([0, 3]))
            if k == 450:
                bank.start_trip(np.array([2]))
            if k == pickle_at:
                bank = pickle.loads(pickle.dumps(bank))
            steps.append({**bank.step(frame), "alone": alone.step(frame)})
    return steps, bank


def test_the_shift_mass_kernel_steps_every_variant_like_the_numpy_step_and_learns_the_same_state():
    log = _shifting_log()
    reference, numpy_bank = _run_shift_bank("numpy", log)
    compiled, numba_bank = _run_shift_bank("numba", log, pickle_at=380)
    plan = KernelPlan(numba_bank.estimators_, {v.name: v.mass_source for v in SHIFT_VARIANTS})
    assert [(g.family.name, g.names) for g in plan.mass_groups] == [("shift", ("shift_mass", "shift_quick"))]
    _assert_same(reference, compiled)
    for name in ("shift_mass", "shift_quick"):  # the learned state, continued from the pickled copy
        want, got = numpy_bank.estimators_[name], numba_bank.estimators_[name]
        state = [field for field, value in vars(want).items() if field.endswith("_") and isinstance(value, np.ndarray)]
        assert len(state) == 29
        for field in state:
            np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)
    for name in ("shift_mass", "shift_quick", "alone"):  # every branch ran: events, reports, withheld, gated
        outputs = {output: np.array([step[name][output] for step in compiled]) for output in
                   ("mass_kg", "updated", "gated", "mass_withheld")}
        assert outputs["updated"].sum() > 50 and outputs["gated"].sum() > 20, name
        assert np.isfinite(outputs["mass_kg"]).sum() > 1000 and outputs["mass_withheld"].sum() > 100, name
        np.testing.assert_array_equal(outputs["mass_withheld"], np.isnan(outputs["mass_kg"]))


def test_shift_mass_whole_series_rows_equal_the_frame_by_frame_reference_across_admissions():
    log = _shifting_log(duration_s=60.0)
    vehicles = {slot * 3 + turn: {f: float(getattr(log.vehicle, f)[slot]) * (1.0 + 0.01 * turn) for f in VEHICLE_FIELDS}
                for slot in range(log.vehicle.n_slots) for turn in range(3)}
    t, slot, truck, signals = _rows_of(log, 3)
    t = t + 1000.5  # times whose differences τ = t − t_start round: a row given another time would show
    half = np.searchsorted(t, t[len(t) // 2])
    columns = {}
    for backend in ("numpy", "numba"):
        with using(backend):
            stepper = FrameStepper(SHIFT_VARIANTS, vehicles, log.vehicle.n_slots)
            parts = [stepper.step_rows(t[a:b], log.dt_s, slot[a:b], truck[a:b], {k: v[a:b] for k, v in signals.items()})
                     for a, b in ((0, half), (half, len(t)))]
        columns[backend] = {column: np.concatenate([p[column] for p in parts]) for column in parts[0]}
    assert KernelPlan(stepper.bank.estimators_, {}).all_compiled
    _assert_same_columns(columns["numpy"], columns["numba"])
    assert columns["numba"]["shift_mass.updated"].sum() > 50
    assert np.isfinite(columns["numba"]["shift_quick.mass_kg"]).sum() > 500
