"""estimators.testing.check_estimator: every built-in estimator and the docs' worked example pass; an
estimator broken in one way fails the check for that way, saying which check and why."""

import importlib

import pytest

from estimators.bank import VariantSpec
from estimators.presets import PRESETS
from estimators.registry import REGISTRY
from estimators.testing import CHECKS, EstimatorCheckError, check_estimator

#: Each check's deliberately broken estimator: a subclass of the worked example that breaks one rule.
BROKEN = '''
import dataclasses

import numpy as np

from estimators.base import GRAVITY
from .smoothed import SmoothedSlope


class DegreesOut(SmoothedSlope):
    def step(self, frame, mass_kg=None, features=None):
        out = super().step(frame, mass_kg, features)
        return {**out, "slope_rad": np.degrees(out["slope_rad"])}


class StateView(SmoothedSlope):
    def step(self, frame, mass_kg=None, features=None):
        out = super().step(frame, mass_kg, features)
        return {**out, "slope_rad": self.slope_}


class UpdatesOnNaN(SmoothedSlope):
    def step(self, frame, mass_kg=None, features=None):
        rate = np.nan_to_num((frame.wheel_speed_mps - self.previous_speed_) / frame.dt_s)
        sine = (frame.accel_long_mps2 - rate) / GRAVITY
        update = frame.active.copy()
        alpha = frame.dt_s / (self.time_constant_s + frame.dt_s)
        self.slope_[update] += alpha * (np.arcsin(np.clip(sine[update], -0.5, 0.5)) - self.slope_[update])
        np.copyto(self.previous_speed_, frame.wheel_speed_mps, where=frame.active)
        return {"slope_rad": self.slope_.copy(), "updated": update}


class IgnoresActive(SmoothedSlope):
    def step(self, frame, mass_kg=None, features=None):
        return super().step(dataclasses.replace(frame, active=np.ones_like(frame.active)), mass_kg, features)


class ResetsAll(SmoothedSlope):
    def reset(self, slots):
        super().reset(np.arange(self.slope_.shape[0]))


class FleetMean(SmoothedSlope):
    def step(self, frame, mass_kg=None, features=None):
        out = super().step(frame, mass_kg, features)
        self.slope_[:] = 0.9 * self.slope_ + 0.1 * self.slope_.mean()
        return out


class ForgetsOnPickle(SmoothedSlope):
    def __getstate__(self):
        return {**self.__dict__, "previous_speed_": np.full_like(self.previous_speed_, np.nan)}


class FillsGaps(SmoothedSlope):
    def step(self, frame, mass_kg=None, features=None):
        np.nan_to_num(frame.wheel_speed_mps, copy=False)
        return super().step(frame, mass_kg, features)


class Jittered(SmoothedSlope):
    def _allocate(self, n_slots):
        super()._allocate(n_slots)
        self.rng_ = np.random.default_rng()

    def step(self, frame, mass_kg=None, features=None):
        out = super().step(frame, mass_kg, features)
        return {**out, "slope_rad": out["slope_rad"] + 1e-6 * self.rng_.standard_normal(out["slope_rad"].shape)}


class RenamedParameter(SmoothedSlope):
    def __init__(self, tau_s: float = 2.0):
        super().__init__(tau_s)
'''
#: check -> (broken class, what its failure message says)
FAILURES = {
    "outputs": [("DegreesOut", r"output slope_rad takes values from .* outside \[-1.5708, 1.5708\] rad: is it in rad"),
                ("StateView", r"output slope_rad returned at step \d+ changed at step \d+: return a copy")],
    "nan_inputs": [("UpdatesOnNaN", r"one NaN accel_long_mps2 at slot 1 made slope_rad NaN there 0 step\(s\) "
                                    r"later: a NaN input must not enter the state")],
    "inactive_slots": [("IgnoresActive", r"inactive slot: slope_rad changed from 0\.0\d+ to 0\.0\d+ at slot 1; "
                                         r"such a slot keeps its state")],
    "reset_isolates_slots": [("ResetsAll", r"the other slots after reset\(\[1\]\): output slope_rad differs")],
    "batched_equals_per_slot": [("FleetMean", r"slot 0 of the batch against a one-slot estimator: output slope_rad")],
    "pickle_round_trip": [("ForgetsOnPickle", r"the unpickled copy: output slope_rad differs 0 step")],
    "frame_not_mutated": [("FillsGaps", r"step 0 changed the frame's wheel_speed_mps")],
    "deterministic": [("Jittered", r"a second estimator on the same frames: output slope_rad differs 0 step")],
    "hyperparameters": [("RenamedParameter", r"__init__ argument\(s\) tau_s not stored as attributes")],
}


@pytest.fixture(scope="module")
def broken(plugin_package, tmp_path_factory):
    """The module of the broken estimators (a real, importable module: the pickle check needs one)."""
    directory = tmp_path_factory.mktemp("broken")
    plugin_package(directory, "conformance_broken", {"broken": BROKEN})
    with pytest.MonkeyPatch.context() as patch:
        patch.syspath_prepend(str(directory))
        yield importlib.import_module("conformance_broken.broken")


#: Hyperparameters that describe the check's log (estimators.synthetic.coupled_log: wheel speed noise 0.003 m/s,
#: torque noise 1 %, no shifts) to a kind whose defaults describe the bench's sensors.
CHECK_LOG_SENSORS = {"shift_mass": {"wheel_speed_std_mps": 0.003, "force_std_N": 20.0}}


def _variants():
    slope_kinds = set(PRESETS["tuned"])
    cases = [VariantSpec(kind, kind) for kind in REGISTRY]
    return cases + [VariantSpec(f"{kind}_tuned", kind, preset="tuned") for kind in REGISTRY if kind in slope_kinds]


@pytest.mark.parametrize("variant", _variants(), ids=lambda v: v.name)
def test_every_built_in_estimator_passes_every_check(variant):
    cls = REGISTRY[variant.kind][0]
    params = {**REGISTRY[variant.kind][1], **CHECK_LOG_SENSORS.get(variant.kind, {}), **variant.resolved_params()}
    assert check_estimator(cls, params) == list(CHECKS)


def test_every_check_has_a_broken_estimator_that_fails_it():
    assert set(FAILURES) == set(CHECKS)


@pytest.mark.parametrize("check,cls_name,message", [(c, n, m) for c, cases in FAILURES.items() for n, m in cases],
                         ids=lambda x: x if isinstance(x, str) and x.isidentifier() else "")
def test_a_broken_estimator_fails_its_check_saying_which_and_why(broken, check, cls_name, message):
    cls = getattr(broken, cls_name)
    with pytest.raises(EstimatorCheckError, match=message) as caught:
        check_estimator(cls, checks=[check])
    assert caught.value.check == check
    assert str(caught.value).startswith(f"check_estimator({cls_name}): check {check!r} failed: ")


def test_the_worked_example_passes_and_unknown_checks_are_named(broken):
    smoothed = importlib.import_module(f"{broken.__name__.rpartition('.')[0]}.smoothed")
    assert check_estimator(smoothed.SmoothedSlope) == list(CHECKS)
    assert check_estimator(smoothed.SmoothedSlope, {"time_constant_s": 0.5}, ["pickle_round_trip"]) == [
        "pickle_round_trip"]
    with pytest.raises(ValueError, match=r"unknown check\(s\) \['pickles'\]; checks: outputs, nan_inputs"):
        check_estimator(smoothed.SmoothedSlope, checks=["pickles"])


def test_an_exception_inside_a_check_fails_that_check(broken):
    with pytest.raises(EstimatorCheckError, match=r"check 'outputs' failed: raised ValueError: SmoothedSlope: "
                                                  r"hyperparameter time_constant_s=-1.0 is invalid"):
        check_estimator(broken.DegreesOut, {"time_constant_s": -1.0})
