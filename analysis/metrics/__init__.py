"""Scores of a run: per-truck metrics, driving conditions, fleet means with bootstrap CIs.

:mod:`~analysis.metrics.bootstrap`: percentile bootstrap CIs of a mean over trucks
:mod:`~analysis.metrics.conditions`: accuracy per driving condition (turning, grade, speed, shifting, braking, ...)
:mod:`~analysis.metrics.errors`: the computations behind the metrics: per-sample errors to one value per group
:mod:`~analysis.metrics.group_means`: means per group that do not depend on the other groups' rows
:mod:`~analysis.metrics.registry`: every metric once: name, unit, definition, computation, commands
:mod:`~analysis.metrics.samples`: a run's scored truck-steps: truth, estimates, per-sample errors, truck facts
:mod:`~analysis.metrics.scores`: per truck, per truck and condition, fleet means with CIs, as files
:mod:`~analysis.metrics.summary`: one row per (truck, trip, estimator, quantity), fleet means, the fleet table
"""

from analysis.metrics.bootstrap import bootstrap_ci, bootstrap_means
from analysis.metrics.conditions import (
    LABEL_COLUMNS, DrivingConditions, condition_accuracy, condition_truck_scores, format_condition_table,
    truck_rmse_column,
)
from analysis.metrics.errors import ErrorColumns, finite, settling_times
from analysis.metrics.group_means import Groups, group_ids, grouped_means
from analysis.metrics.registry import (
    COMMAND_METRICS, COUNT_UNITS, ERROR_UNIT, ERROR_UNITS, METRICS, POOLED_METRICS, check_metric, group_metrics,
    metrics_of, pooled_rmse, sample_value,
)
from analysis.metrics.samples import (
    SAMPLE_UNITS, SampleSums, ScoredRun, accuracy_sums, accuracy_table, add_errors, error_column, iter_scored,
    metric_column, pooled_accuracy, read_scored, scan_scored, scored_mask, scored_variants, truck_facts,
)
from analysis.metrics.scores import (
    ALL, FILES, SCORE_METRICS, ConditionPass, RunScores, fleet_scores, metric_table, score_run, write_scores,
)
from analysis.metrics.summary import (
    FLEET_TABLE_MEANS, N_RESAMPLES, QUANTITIES, estimate_columns, fleet_means, fleet_table, format_fleet_table,
    format_interval, score_steps, summarize_run,
)

__all__ = [
    "ALL", "COMMAND_METRICS", "COUNT_UNITS", "ERROR_UNIT", "ERROR_UNITS", "FILES", "FLEET_TABLE_MEANS", "LABEL_COLUMNS",
    "METRICS", "N_RESAMPLES", "POOLED_METRICS", "QUANTITIES", "SAMPLE_UNITS", "SCORE_METRICS", "ConditionPass",
    "DrivingConditions", "ErrorColumns", "Groups", "RunScores", "SampleSums", "ScoredRun", "accuracy_sums",
    "accuracy_table", "add_errors", "bootstrap_ci", "bootstrap_means", "check_metric", "condition_accuracy",
    "condition_truck_scores", "error_column", "estimate_columns", "finite", "fleet_means", "fleet_scores",
    "fleet_table", "format_condition_table", "format_fleet_table", "format_interval", "group_ids", "group_metrics",
    "grouped_means", "iter_scored", "metric_column", "metric_table", "metrics_of", "pooled_accuracy", "pooled_rmse",
    "read_scored", "sample_value", "scan_scored", "score_run", "score_steps", "scored_mask", "scored_variants",
    "settling_times", "summarize_run", "truck_facts", "truck_rmse_column", "write_scores",
]
