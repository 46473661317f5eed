"""analysis.metrics.registry: every metric against its closed form, sufficient statistics that merge, one vocabulary
that every command and the README use, and one-line errors for unknown names.

Closed forms on e = (3, −4, 12, NaN, inf): the finite errors are 3, −4, 12 (n = 3), so rmse = √(169/3),
bias = 11/3, max |e| = 12, final error = 12, P95 of |e| = 3 sorted (3, 4, 12): 4 + 0.9·(12 − 4) = 11.2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.metrics.errors import settling_times
from analysis.metrics.registry import (
    COMMAND_METRICS, ERROR_UNIT, METRICS, POOLED_METRICS, check_metric, group_metrics, metrics_of, pooled_rmse,
    sample_value,
)
from runner.cli.main import build_parser

ERRORS = np.array([3.0, -4.0, 12.0, np.nan, np.inf])
CLOSED_FORMS = {"rmse": math.sqrt(169 / 3), "bias": 11 / 3, "p95_abs_error": 11.2, "max_abs_error": 12.0,
                "final_error": 12.0, "n_samples": 3}


@pytest.mark.parametrize("name, expected", CLOSED_FORMS.items())
def test_each_error_metric_matches_its_closed_form_and_leaves_non_finite_errors_out(name, expected):
    assert sample_value(name, ERRORS) == pytest.approx(expected, rel=1e-15)
    assert math.isnan(sample_value(name, np.array([np.nan, -np.inf]))) or name == "n_samples"


def test_group_metrics_is_per_group_and_per_column():
    errors = pd.DataFrame({"a": np.r_[ERRORS, 1.0, -1.0], "b": np.r_[np.zeros(5), 2.0, 2.0]})
    groups = np.array(["g1"] * 5 + ["g2"] * 2)
    table = group_metrics(errors, [groups], list(CLOSED_FORMS))
    assert list(table.index) == ["g1", "g2"]
    for name, expected in CLOSED_FORMS.items():
        assert table.loc["g1", (name, "a")] == pytest.approx(expected, rel=1e-15)
    assert table.loc["g2", ("rmse", "a")] == 1.0 and table.loc["g2", ("bias", "a")] == 0.0
    assert table.loc["g2", ("final_error", "a")] == -1.0 and table.loc["g1", ("rmse", "b")] == 0.0
    assert table.loc["g2", ("n_samples", "b")] == 2


def test_pooled_metrics_merge_exactly_through_their_sufficient_statistics():
    rng = np.random.default_rng(2)
    e = rng.normal(0.3, 2.0, 1000)
    parts = np.split(e, [137, 600])
    assert POOLED_METRICS == ("rmse", "bias")
    for name in POOLED_METRICS:
        metric = METRICS[name]
        sums = sum(float(np.sum(metric.term(part))) for part in parts)
        merged = metric.finish_sums(sums, sum(part.size for part in parts))
        assert merged == pytest.approx(sample_value(name, e), rel=1e-12)
    per_part = np.array([sample_value("rmse", part) for part in parts])
    counts = np.array([part.size for part in parts])
    assert pooled_rmse(counts, per_part) == pytest.approx(sample_value("rmse", e), rel=1e-12)
    assert math.isnan(pooled_rmse(np.zeros(2, dtype=int), np.full(2, np.nan)))


def test_derived_metrics_come_from_their_source_column_and_the_relative_scale_is_percent_of_the_true_mass():
    trucks = pd.DataFrame({"rmse": [100.0, 300.0], "bias": [-50.0, 20.0], "final_error": [-7.0, 7.0],
                           "mass_true_kg": [10_000.0, 30_000.0]})
    assert METRICS["abs_bias"].of_trucks(trucks, "mass").tolist() == [50.0, 20.0]
    assert METRICS["abs_final_error"].of_trucks(trucks, "slope").tolist() == [7.0, 7.0]
    assert METRICS["rmse_pct"].of_trucks(trucks, "mass").tolist() == [1.0, 1.0]
    assert np.isnan(METRICS["rmse_pct"].of_trucks(trucks, "slope")).all()  # a mass metric
    assert METRICS["rmse"].of_trucks(trucks, "mass", "relative").tolist() == [1.0, 1.0]
    assert METRICS["abs_bias"].of_trucks(trucks, "mass", "relative").tolist() == [0.5, pytest.approx(2 / 30)]
    assert METRICS["rmse"].of_trucks(trucks, "slope", "relative").tolist() == [100.0, 300.0]  # deg stay deg


def test_settling_metrics_are_the_settling_time_into_their_band():
    t = np.arange(10.0)
    rel = np.array([0.5, 0.3, 0.1, 0.04, 0.06, 0.03, 0.01, 0.01, 0.01, 0.01])
    ids = np.array(["a"] * 10)
    scored = np.ones(10, dtype=bool)
    assert METRICS["t_conv_5pct_s"].over_time(t, ids, rel, scored, {})["a"] == 5.0
    assert METRICS["t_conv_2pct_s"].over_time(t, ids, rel, scored, {})["a"] == 6.0
    assert settling_times(t, ids, rel, 0.05)["a"] == 5.0
    window = {"converged_window_s": 4.0, "converged_tolerance": 0.05}
    assert bool(METRICS["converged"].over_time(t, ids, rel, scored, window)["a"])
    assert not METRICS["converged"].over_time(t, ids, rel, scored, {**window, "converged_window_s": 6.0})["a"]


def test_one_vocabulary_every_command_metric_is_registered_with_a_unit_and_a_definition():
    offered = [name for names in COMMAND_METRICS.values() for name in names]
    assert set(offered) == set(METRICS)  # nothing registered that no command offers
    for name, metric in METRICS.items():
        assert metric.name == name and metric.definition and metric.label and metric.commands
        assert metric.unit_for("slope") == ("deg" if metric.unit == ERROR_UNIT else metric.unit)
    assert METRICS["rmse"].unit_for("mass") == "kg" and METRICS["rmse"].unit_for("mass", "relative") == "% of true mass"
    assert metrics_of("summary") == ("rmse", "rmse_pct", "bias", "p95_abs_error", "max_abs_error", "final_error",
                                     "n_samples", "converged", "t_conv_5pct_s", "t_conv_2pct_s", "gated_share",
                                     "updated_share")  # the summary.parquet contract, in its column order
    assert metrics_of("compare") == ("rmse", "abs_bias", "p95_abs_error", "max_abs_error", "abs_final_error")
    assert metrics_of("map") == ("rmse", "bias", "median_truck_p95", "n_samples", "n_trucks")


def test_an_unknown_metric_is_one_line_naming_the_source_and_listing_the_commands_metrics():
    assert check_metric("rmse", "map") is METRICS["rmse"]
    with pytest.raises(ValueError) as error:
        check_metric("rmsd", "map", "runs/x")
    assert str(error.value) == ("runs/x: unknown metric 'rmsd' for map; available: rmse, bias, median_truck_p95, "
                                "n_samples, n_trucks")
    with pytest.raises(ValueError, match=r"^unknown metric 't_conv_5pct_s' for compare \(a metric of summary, "
                                         r"scores\); available: rmse, abs_bias, "):
        check_metric("t_conv_5pct_s", "compare")


def test_the_readme_table_and_the_cli_help_list_the_registry_metrics():
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = readme[readme.index("### Metrics"):readme.index("### Each command in detail")]
    rows = [line for line in section.splitlines() if line.startswith("| `")]
    documented = {name.strip("` ") for row in rows for name in row.split("|")[1].split(",")}
    assert documented == set(METRICS)
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for command in ("scores", "compare", "map"):
        option = next(a for a in commands[command]._actions if "--metric" in a.option_strings)
        assert ", ".join(metrics_of(command)) in option.help, command
