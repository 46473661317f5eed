"""Accuracy per driving condition: straight or turning, grade, speed, shifting, braking, faults, class, load.

Every scored sample (:mod:`analysis.metrics.samples`) gets one label per condition
family from the truth the runner recorded (intervals closed on the left):

==============  ==============================================================
motion          path curvature κ = |r|/v of the true yaw rate r and speed v:
                straight κ < 1/1000 m⁻¹ ≤ curve < 1/250 m⁻¹ ≤ turning (radius
                R = 1/κ above 1000 m, 250–1000 m, at most 250 m; the default
                network's curves have radii of 40–500 m); below 1 m/s the
                curvature is not defined and the sample is "slow"
grade           100·tan β of the true slope β: steep down < −5 % ≤ moderate
                down < −2 % ≤ flat < 2 % ≤ moderate up < 5 % ≤ steep up
speed           true speed in 5 m/s bins up to 20 m/s and above
shifting        the plant is in a gear shift (traction interrupted) or in gear
braking         the plant's brakes are applied or not
faults          any ``fault.*`` flag of the step is set, or none (clean)
truck_class     the truck's class
load            load / largest payload of the class: < 1/3 ≤ · < 2/3 ≤ ·
==============  ==============================================================

Per label, pooled over the samples (:func:`condition_accuracy`): n samples,
n trucks, RMSE and bias of every estimator
(:func:`analysis.metrics.samples.accuracy_table`) and, for an IMM variant, the mean
probability of its kinematic mode — the paper's claim is that it is high on
straights and low in turns.  Per truck and label (:func:`condition_truck_scores`):
RMSE, bias and 95th percentile of |e| in the units of :mod:`analysis.metrics.summary`
(kg, deg; ``rmse_pct`` for mass), whose means over trucks with bootstrap
intervals (:func:`analysis.metrics.summary.fleet_means`) join the pooled table
(:func:`with_fleet_intervals`).
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from analysis.report.document import format_number
from analysis.metrics.errors import ErrorColumns
from analysis.metrics.registry import METRICS, group_metrics, metrics_of
from analysis.metrics.samples import SAMPLE_UNITS, SampleSums, metric_column, pooled_accuracy
from analysis.metrics.summary import QUANTITIES, estimate_errors, format_interval
from analysis.rundir import ALL_FAULTS, fault_columns, true_column

#: Step columns the labels are made from (besides the truck facts every scored sample carries).
LABEL_COLUMNS = [*(true_column(name) for name in ("yaw_rate_radps", "speed_mps", "shifting", "brake")), ALL_FAULTS]


def _interval_labels(values: np.ndarray, edges: tuple[float, ...], names: list[str]) -> pd.Categorical:
    """Ordered labels of ``values`` in [−∞, e₀), [e₀, e₁), …, [e_last, ∞)."""
    return pd.Categorical.from_codes(_interval_codes(values, edges), categories=names, ordered=True)


def _interval_codes(values: np.ndarray, edges: tuple[float, ...]) -> np.ndarray:
    """Index k of the interval [e_{k−1}, e_k) holding each value (e_{−1} = −∞, e_n = ∞)."""
    return np.searchsorted(np.asarray(edges, dtype=float), values, side="right")


def _two_way(flags: np.ndarray, on: str, off: str) -> pd.Categorical:
    return pd.Categorical.from_codes(np.asarray(flags, dtype=bool).astype(np.int8), categories=[off, on], ordered=True)


def _ascending(name: str, values: tuple[float, ...]) -> tuple[float, ...]:
    values = tuple(float(v) for v in values)
    if not values or any(b <= a for a, b in itertools.pairwise(values)):
        raise ValueError(f"{name} = {values!r} must be a non-empty strictly increasing sequence")
    return values


class DrivingConditions:
    """Label samples with their driving condition in every family (table in the module docstring).

    Parameters
    ----------
    curvature_per_m : tuple of 2 float
        κ edges straight / curve / turning, 1/m.
    min_speed_mps : float
        Below this speed κ = |r|/v is not defined: motion "slow".
    grade_pct : tuple of 2 float
        |grade| edges flat / moderate / steep, percent (applied up and down).
    speed_mps : tuple of float
        Speed bin edges, m/s.
    load_share : tuple of float
        Load-share bin edges (share of the class's largest payload).

    Raises
    ------
    ValueError
        Edges that are not strictly increasing, or negative |·| edges.
    """

    families = ("motion", "grade", "speed", "shifting", "braking", "faults", "truck_class", "load")

    def __init__(
        self,
        curvature_per_m: tuple[float, float] = (1 / 1000, 1 / 250),
        min_speed_mps: float = 1.0,
        grade_pct: tuple[float, float] = (2.0, 5.0),
        speed_mps: tuple[float, ...] = (5.0, 10.0, 15.0, 20.0),
        load_share: tuple[float, ...] = (1 / 3, 2 / 3),
    ) -> None:
        self.curvature_per_m = _ascending("curvature_per_m", curvature_per_m)
        self.grade_pct = _ascending("grade_pct", grade_pct)
        self.speed_mps = _ascending("speed_mps", speed_mps)
        self.load_share = _ascending("load_share", load_share)
        for name in ("curvature_per_m", "grade_pct"):
            if len(getattr(self, name)) != 2 or getattr(self, name)[0] <= 0:
                raise ValueError(f"{name} = {getattr(self, name)!r} must be two positive increasing edges")
        if not min_speed_mps > 0:
            raise ValueError(f"min_speed_mps = {min_speed_mps!r} must be > 0")
        self.min_speed_mps = float(min_speed_mps)

    def labels(self, steps: pd.DataFrame) -> pd.DataFrame:
        """One ordered categorical column per family, on the index of ``steps``.

        ``steps`` holds :data:`LABEL_COLUMNS` (``fault.*`` = any number of
        fault flags, none meaning clean), ``true.slope_rad``, ``truck_class``
        and ``load_share``.  A categorical ``truck_class`` (as
        :func:`analysis.metrics.samples.read_scored` gives) keeps its categories, so
        the labels of two groups of trucks have the same categories.
        """
        (k1, k2), (g1, g2) = self.curvature_per_m, self.grade_pct
        speed = steps[true_column("speed_mps")].to_numpy(dtype=float)
        slow = ~(speed >= self.min_speed_mps)
        curvature = np.abs(steps[true_column("yaw_rate_radps")].to_numpy(dtype=float)) / np.where(slow, np.inf, speed)
        motion_names = [f"straight R > {1 / k1:g} m", f"curve R {1 / k2:g}–{1 / k1:g} m", f"turning R ≤ {1 / k2:g} m",
                        f"slow v < {self.min_speed_mps:g} m/s"]
        motion = np.where(slow, len(motion_names) - 1, _interval_codes(curvature, (k1, k2)))
        grade = 100.0 * np.tan(steps[true_column("slope_rad")].to_numpy(dtype=float))
        faults = fault_columns(list(steps.columns))
        any_fault = steps[faults].to_numpy(dtype=bool).any(axis=1) if faults else np.zeros(len(steps), bool)
        v, s = self.speed_mps, self.load_share
        classes = steps["truck_class"]
        names = classes.cat.categories if isinstance(classes.dtype, pd.CategoricalDtype) else classes.unique()
        labels = {
            "motion": pd.Categorical.from_codes(motion, categories=motion_names, ordered=True),
            "grade": _interval_labels(grade, (-g2, -g1, g1, g2), [
                f"steep down < −{g2:g} %", f"moderate down −{g2:g}…−{g1:g} %", f"flat |g| < {g1:g} %",
                f"moderate up {g1:g}–{g2:g} %", f"steep up ≥ {g2:g} %"]),
            "speed": _interval_labels(speed, v, [f"< {v[0]:g} m/s"] + [
                f"{a:g}–{b:g} m/s" for a, b in itertools.pairwise(v)] + [f"≥ {v[-1]:g} m/s"]),
            "shifting": _two_way(steps[true_column("shifting")].to_numpy(dtype=bool), "shifting", "in gear"),
            "braking": _two_way(steps[true_column("brake")].to_numpy(dtype=bool), "braking", "not braking"),
            "faults": _two_way(any_fault, "fault active", "clean"),
            "truck_class": pd.Categorical(classes.astype(str), categories=sorted(map(str, names)), ordered=True),
            "load": _interval_labels(steps["load_share"].to_numpy(dtype=float), s, [f"load < {s[0]:.0%}"] + [
                f"load {a:.0%}–{b:.0%}" for a, b in itertools.pairwise(s)] + [f"load ≥ {s[-1]:.0%}"]),
        }
        return pd.DataFrame(labels, index=steps.index)


def condition_sums(
    steps: pd.DataFrame, variants: dict[str, list[str]], conditions: DrivingConditions | None = None
) -> dict[str, pd.DataFrame]:
    """{family: :func:`analysis.metrics.samples.accuracy_sums` by label (column ``bin``)} of ``steps``, to merge with
    :func:`pooled_condition_accuracy`."""
    conditions = conditions or DrivingConditions()
    labels = conditions.labels(steps)
    sums = SampleSums(steps, variants)  # the per-sample terms once for every family
    return {family: sums.table([labels[family].rename("bin")]) for family in conditions.families}


def pooled_condition_accuracy(
    sums: list[dict[str, pd.DataFrame]], variants: dict[str, list[str]], conditions: DrivingConditions | None = None
) -> pd.DataFrame:
    """:func:`condition_accuracy` over every group of trucks, from the groups' :func:`condition_sums`."""
    conditions = conditions or DrivingConditions()
    tables = []
    for family in conditions.families:
        table = pooled_accuracy([part[family] for part in sums], ["bin"], variants)
        table.insert(0, "condition", family)
        table["bin"] = table["bin"].astype(str)
        tables.append(table)
    return pd.concat(tables, ignore_index=True)


def condition_accuracy(
    steps: pd.DataFrame, variants: dict[str, list[str]], conditions: DrivingConditions | None = None
) -> pd.DataFrame:
    """Accuracy of every estimator per driving condition.

    Parameters
    ----------
    steps : DataFrame
        Scored samples with their errors (:func:`analysis.metrics.samples.add_errors`)
        and the columns :meth:`DrivingConditions.labels` reads.
    variants : dict
        {variant: [quantity, ...]}.
    conditions : DrivingConditions, optional
        The bins (default: the module docstring's).

    Returns
    -------
    DataFrame
        One row per (condition family, label) with samples, families in
        :attr:`DrivingConditions.families` order, labels in their order:
        ``condition``, ``bin``, then the columns of
        :func:`analysis.metrics.samples.accuracy_table`.
    """
    return pooled_condition_accuracy([condition_sums(steps, variants, conditions)], variants, conditions)


#: Per-truck condition metrics (units of :mod:`analysis.metrics.summary`) that get fleet means.
CONDITION_METRICS = metrics_of("conditions")
#: Those of them computed from the errors (``rmse_pct`` derives from ``rmse``), after the sample count.
_TRUCK_ERROR_METRICS = ("n_samples", *(n for n in CONDITION_METRICS if METRICS[n].of_errors))


#: Columns of :func:`condition_truck_scores`.
TRUCK_SCORE_COLUMNS = ["truck_id", "estimator", "quantity", "unit", "condition", "label", "n_samples",
                       *CONDITION_METRICS]


def condition_truck_parts(
    steps: pd.DataFrame, variants: dict[str, list[str]], conditions: DrivingConditions | None = None
) -> pd.DataFrame:
    """:func:`condition_truck_scores` of whole trucks' ``steps``, unsorted, with the sort keys ``family_rank`` and
    ``label_rank``: :func:`merge_condition_truck_scores` of the parts of disjoint groups of trucks is the table of
    all of them."""
    if steps.empty:
        return pd.DataFrame(columns=[*TRUCK_SCORE_COLUMNS, "family_rank", "label_rank"])
    conditions = conditions or DrivingConditions()
    labels = conditions.labels(steps)
    pairs = [(v, q) for v, qs in variants.items() for q in qs]
    errors = pd.DataFrame({pair: estimate_errors(steps, *pair) for pair in pairs}, index=steps.index)
    errors.columns = pd.MultiIndex.from_tuples(pairs, names=["estimator", "quantity"])
    errors = ErrorColumns(errors)  # |e| sorted once for every family
    truck = steps["truck_id"].astype("category").rename("truck_id")  # categorical: fast grouping
    parts = []
    for family in conditions.families:
        wide = group_metrics(errors, [truck, labels[family].rename("label")], _TRUCK_ERROR_METRICS)
        long = wide.stack(["estimator", "quantity"])
        part = long[long["n_samples"] > 0].reset_index()
        parts.append(part.assign(condition=family, family_rank=len(parts), label_rank=part["label"].cat.codes,
                                 label=part["label"].astype(str)))
    table = pd.concat(parts, ignore_index=True)
    mass = table["quantity"] == "mass"
    table["truck_id"] = table["truck_id"].astype(str)
    present, first_row = np.unique(truck.cat.codes.to_numpy(), return_index=True)  # a truck fact: its first row's
    true_mass = table["truck_id"].map(pd.Series(steps["mass_true_kg"].to_numpy()[first_row],
                                                index=truck.cat.categories.astype(str)[present]))
    table["rmse_pct"] = np.where(mass, METRICS["rmse_pct"].of_trucks(table.assign(mass_true_kg=true_mass), "mass"),
                                 np.nan)
    table["unit"] = table["quantity"].map({q: u for q, (*_rest, u) in QUANTITIES.items()})
    table["n_samples"] = table["n_samples"].astype(np.int64)
    return table[[*TRUCK_SCORE_COLUMNS, "family_rank", "label_rank"]]


def merge_condition_truck_scores(parts: list[pd.DataFrame]) -> pd.DataFrame:
    """The :func:`condition_truck_scores` table of the trucks of all :func:`condition_truck_parts`, sorted."""
    filled = [part for part in parts if len(part)]
    if not filled:
        return pd.DataFrame(columns=TRUCK_SCORE_COLUMNS)
    table = pd.concat(filled, ignore_index=True)
    table = table.sort_values(["family_rank", "estimator", "quantity", "label_rank", "truck_id"], kind="stable")
    return table[TRUCK_SCORE_COLUMNS].reset_index(drop=True)


def condition_truck_scores(
    steps: pd.DataFrame, variants: dict[str, list[str]], conditions: DrivingConditions | None = None
) -> pd.DataFrame:
    """Accuracy of every estimator per truck and driving condition.

    For truck i, label L and the errors e_k of :func:`analysis.metrics.summary.estimate_errors`
    (kg, deg) at its scored samples k with label L and a finite estimate:
    ``rmse`` = √(mean e²), ``bias`` = mean e, ``p95_abs_error`` = 95th
    percentile of |e|, and for mass ``rmse_pct`` = 100·rmse / m_i.

    Parameters
    ----------
    steps : DataFrame
        Scored samples (:func:`analysis.metrics.samples.read_scored` with
        :data:`LABEL_COLUMNS`): ``truck_id``, truths, estimates,
        ``mass_true_kg`` and the columns :meth:`DrivingConditions.labels` reads.
    variants : dict
        {variant: [quantity, ...]}.
    conditions : DrivingConditions, optional

    Returns
    -------
    DataFrame
        Long format, one row per (truck, estimator, quantity, condition,
        label) with samples: :data:`TRUCK_SCORE_COLUMNS` — ``truck_id``,
        ``estimator``, ``quantity``, ``unit``, ``condition``, ``label``,
        ``n_samples``, ``rmse``, ``rmse_pct`` (NaN for slope), ``bias``,
        ``p95_abs_error``; families in :attr:`DrivingConditions.families`
        order, labels in their order.
    """
    return merge_condition_truck_scores([condition_truck_parts(steps, variants, conditions)])


def truck_rmse_column(variant: str, quantity: str) -> str:
    """Column of the pooled table holding the mean over trucks of the per-truck RMSE (deg; % for mass)."""
    return metric_column(variant, quantity, "truck_rmse")


def with_fleet_intervals(table: pd.DataFrame, fleet: pd.DataFrame) -> pd.DataFrame:
    """The pooled condition table with, per (variant, quantity), the fleet mean of the per-truck RMSE and its CI.

    Parameters
    ----------
    table : DataFrame
        :func:`condition_accuracy`.
    fleet : DataFrame
        :func:`analysis.metrics.summary.fleet_means` of :func:`condition_truck_scores`
        by estimator, quantity, condition and label (with ``rmse`` and ``rmse_pct``).

    Returns
    -------
    DataFrame
        ``table`` plus :func:`truck_rmse_column` and its ``_ci_low`` /
        ``_ci_high`` (slope: of ``rmse`` in deg, mass: of ``rmse_pct``);
        NaN where no truck has samples of the label.
    """
    out = table.copy()
    keyed = fleet.set_index(["estimator", "quantity", "condition", "label"]).sort_index()
    for variant, quantity in dict.fromkeys(zip(fleet["estimator"], fleet["quantity"])):
        metric = "rmse_pct" if quantity == "mass" else "rmse"
        rows = keyed.loc[(variant, quantity)].reindex(pd.MultiIndex.from_arrays([out["condition"], out["bin"]]))
        for tail in ("", "_ci_low", "_ci_high"):
            out[truck_rmse_column(variant, quantity) + tail] = rows[metric + tail].to_numpy()
    return out


def format_condition_table(table: pd.DataFrame) -> str:
    """The condition table as text: counts, per variant the fleet mean of the per-truck RMSE with its CI, IMM modes.

    Pooled RMSEs and biases are in the CSV.
    """
    if table.empty:
        return "(no scored samples: every truck's record is shorter than the scoring warm-up)"
    shown = table[["condition", "bin", "n_samples", "n_trucks"]].copy()
    for column in [c for c in table.columns if "_truck_rmse_" in c and not c.endswith(("_ci_low", "_ci_high"))]:
        shown[column.replace("_truck_rmse", "")] = [format_interval(*cell) for cell in zip(
            table[column], table[column + "_ci_low"], table[column + "_ci_high"])]
    for column in [c for c in table.columns if c.endswith("_mean")]:
        shown[column] = table[column].map(format_number)
    units = ", ".join(f"{quantity} {unit}" for quantity, unit in SAMPLE_UNITS.items())
    return "\n".join([
        f"per-truck RMSE in each condition, mean over trucks [95 % bootstrap CI over trucks] ({units}); "
        "pooled RMSE and bias in the CSV",
        shown.to_string(index=False),
    ])
