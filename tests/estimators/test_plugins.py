"""Kinds from outside the package: import paths from the working directory, entry points of installed
distributions, and one clear error for each way they can fail."""

import sys

import numpy as np
import pytest

from estimators.bank import EstimatorBank, VariantSpec
from estimators.plugins import ENTRY_POINT_GROUP, PluginError, plugin_dirs
from estimators.registry import REGISTRY, create, installed_kind_names, resolve
from estimators.synthetic import coupled_log

NOT_AN_ESTIMATOR = "class Thing:\n    pass\n"
RAISES_ON_IMPORT = "raise ImportError('the plugin needs libfoo')\n"


def test_an_import_path_from_the_working_directory_resolves_and_runs_in_a_bank(plugin_package, tmp_path,
                                                                               monkeypatch):
    plugin_package(tmp_path, "wd_plugin")
    monkeypatch.chdir(tmp_path)
    kind = resolve("wd_plugin.smoothed:SmoothedSlope")
    assert kind.origin == "import path" and kind.cls.__name__ == "SmoothedSlope"
    assert kind.hyperparameters() == {"time_constant_s": 2.0}
    assert str(tmp_path) in plugin_dirs() and str(tmp_path) in sys.path
    log = coupled_log(n=3, duration_s=60.0)
    bank = EstimatorBank([VariantSpec("mine", "wd_plugin.smoothed:SmoothedSlope", {"time_constant_s": 1.0}),
                          VariantSpec("ckf", "ckf_kinematic")]).bind(log.vehicle)
    steps = [bank.step(frame) for frame in log.frames()]
    assert len(steps) == log.n_steps > 0
    error = steps[-1]["mine"]["slope_rad"] - log.truth["slope_rad"][-1]
    assert np.all(np.abs(error) < 0.02)  # the synthetic road: straight grades, turns, a 0.02 m/s² noise


def test_an_entry_point_adds_a_kind_by_name(plugin_package, installed_distribution, tmp_path):
    plugin_package(tmp_path, "ep_plugin")
    installed_distribution(tmp_path, "ep-plugin", {"smoothed_ep": "ep_plugin.smoothed:SmoothedSlope",
                                                   "ffrls": "ep_plugin.smoothed:SmoothedSlope"})
    kind = resolve("smoothed_ep")
    assert kind.cls.__name__ == "SmoothedSlope"
    assert kind.origin == "entry point ep_plugin.smoothed:SmoothedSlope (ep-plugin)"
    assert create("smoothed_ep", time_constant_s=5.0).time_constant_s == 5.0
    listed = installed_kind_names()
    assert listed[:len(REGISTRY)] == list(REGISTRY) and "smoothed_ep" in listed[len(REGISTRY):]
    assert listed.count("ffrls") == 1 and resolve("ffrls").origin == "built-in"  # no shadowing
    assert resolve("ffrls").cls is REGISTRY["ffrls"][0]


def test_unknown_kind_lists_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown estimator kind 'smoothed'; known: \['ckf_dynamic'.*import path"):
        resolve("smoothed")


@pytest.mark.parametrize("module,kind,message", [
    (None, "pi_missing_module.smoothed:SmoothedSlope",
     r"kind 'pi_missing_module.smoothed:SmoothedSlope': module 'pi_missing_module.smoothed' does not import "
     r"\(ModuleNotFoundError: No module named 'pi_missing_module'\)"),
    ({"broken": RAISES_ON_IMPORT}, "pi_raises.broken:X",
     r"module 'pi_raises.broken' does not import \(ImportError: the plugin needs libfoo\)"),
    ({}, "pi_no_attr.smoothed:Smoothed", r"module 'pi_no_attr.smoothed' has no attribute 'Smoothed'"),
    ({"thing": NOT_AN_ESTIMATOR}, "pi_not_estimator.thing:Thing",
     r"<class 'pi_not_estimator.thing.Thing'> is not an estimator class \(a subclass of estimators.base.Estimator\)"),
    ({}, "pi_no_class.smoothed", r"unknown estimator kind 'pi_no_class.smoothed'"),
    ({}, "pi_empty_class.smoothed:", r"an import path is 'package.module:ClassName'"),
], ids=["no_module", "raises", "no_attribute", "not_an_estimator", "no_colon", "no_class"])
def test_an_import_path_that_does_not_resolve_says_why(plugin_package, tmp_path, monkeypatch, module, kind, message):
    if module is not None:
        plugin_package(tmp_path, kind.split(".")[0], module)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match=message):
        resolve(kind)


@pytest.mark.parametrize("body,message", [
    ("class Half(Estimator):\n    quantity = 'slope'\n    outputs = ('slope_rad',)\n",
     r"Half does not implement _allocate, reset, step"),
    ("class NoQuantity(SmoothedSlope):\n    quantity = 'grade'\n",
     r"NoQuantity.quantity = 'grade'; expected one of \('mass', 'slope', 'mass\+slope'\)"),
    ("class NewOutput(SmoothedSlope):\n    outputs = ('slope_rad', 'grade_pct')\n",
     r"NewOutput.outputs = \('slope_rad', 'grade_pct'\) must be a non-empty tuple of names from "
     r"estimators.base.OUTPUT_KEYS"),
    ("class NoSlope(SmoothedSlope):\n    outputs = ('updated',)\n",
     r"NoSlope.quantity = 'slope' needs the output\(s\) slope_rad"),
], ids=["abstract", "quantity", "new_output", "missing_slope"])
def test_a_class_that_breaks_the_interface_is_refused(plugin_package, tmp_path, monkeypatch, body, message):
    name = body.split("(")[0].removeprefix("class ")
    package = f"pi_iface_{name.lower()}"
    source = "from estimators.base import Estimator\nfrom .smoothed import SmoothedSlope\n\n" + body
    plugin_package(tmp_path, package, {"bad": source})
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PluginError, match=message):
        resolve(f"{package}.bad:{name}")


def test_an_entry_point_that_raises_names_the_entry_point_and_the_error(plugin_package, installed_distribution,
                                                                        tmp_path):
    plugin_package(tmp_path, "ep_raises", {"broken": RAISES_ON_IMPORT})
    installed_distribution(tmp_path, "ep-raises", {"raising_kind": "ep_raises.broken:Filter"})
    expected = (f"kind 'raising_kind': entry point ep_raises.broken:Filter (ep-raises) of group "
                f"'{ENTRY_POINT_GROUP}' raised ImportError: the plugin needs libfoo")
    with pytest.raises(PluginError) as caught:
        resolve("raising_kind")
    assert str(caught.value) == expected
    assert "raising_kind" in installed_kind_names()  # listed by name: loading it is what fails
