"""Scored truck-steps of a run: truth, estimates and per-sample errors, joined with each truck's facts.

The maps, the driving-condition table and anything else that scores samples
(rather than whole trucks) start here.  For a recorded step k of a truck and
an estimator variant v the error is on the relative scale of
:mod:`analysis.metrics.registry`:

* slope: e_k = (β̂_k − β_k) · 180/π, in degrees;
* mass:  e_k = 100 · (m̂_k − m_k) / m_k, in percent of the true mass,

and a step is scored once the truck has been on the road ``warmup_s``
seconds (the run's scoring warm-up, as in :mod:`analysis.metrics.summary`).  Over a
group G of scored samples (an edge, a driving condition, …) the pooled
metrics (:data:`analysis.metrics.registry.POOLED_METRICS`: ``rmse``, ``bias``)
with non-finite errors left out, and n_samples, n_trucks.

A large run is read one truck group at a time (:func:`iter_scored`,
:meth:`analysis.rundir.StepChunks.groups`); :func:`scan_scored` reads each
group once for several readers (the report's condition table and maps).
Pooled metrics merge exactly across groups through their sufficient statistics (:func:`accuracy_sums`,
:func:`pooled_accuracy`): per group G and (variant, quantity) the count
n_G of finite errors and the sum of each pooled metric's term (Σe², Σe),
per IMM variant the count and Σp of its kinematic-mode probability, and
n_trucks (the groups hold disjoint trucks, so it adds up).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import pandas as pd

from analysis.rundir import (
    SCENARIO_DIR, StepChunks, estimate_column, expand_faults, read_experiment, read_trucks, true_column,
)
from analysis.metrics.errors import finite
from analysis.metrics.group_means import Groups
from analysis.metrics.registry import ERROR_UNITS, METRICS, POOLED_METRICS, UNIT_TAGS, percent_of_truth
from analysis.metrics.summary import QUANTITIES, estimate_columns
from sumo_net.fleet import read_fleet
from sumo_net.scenario import Scenario

#: Unit of the per-sample error per quantity (the registry's relative scale).
SAMPLE_UNITS = ERROR_UNITS["relative"]
#: Output of an IMM variant: the probability of its kinematic mode.
MODE_PROBABILITY = "p_kinematic"
#: Truck facts joined onto every step.
TRUCK_FACTS = ("route", "truck_class", "load_kg", "mass_true_kg", "load_share")
#: Of those, the names: categoricals of every value of the run, sorted (labels and groups agree between groups).
NAMED_FACTS = ("route", "truck_class")


def error_column(variant: str, quantity: str) -> str:
    """Name of the per-sample error column of ``variant`` for ``quantity`` (``"<v>.<q>_error"``)."""
    return f"{variant}.{quantity}_error"


def metric_column(variant: str, quantity: str, metric: str) -> str:
    """Name of a grouped metric column, e.g. ``imm_ckf.slope_rmse_deg`` or ``mffrls.mass_rmse_pct``."""
    return f"{variant}.{quantity}_{metric}_{UNIT_TAGS[quantity]}"


def sample_errors(steps: pd.DataFrame, variant: str, quantity: str) -> np.ndarray:
    """Per-sample error of one variant (module docstring: degrees for slope, percent for mass)."""
    suffix, truth, scale, _unit = QUANTITIES[quantity]
    estimate = steps[estimate_column(variant, suffix)].to_numpy(dtype=float)
    true = steps[truth].to_numpy(dtype=float)
    if quantity == "mass":
        return percent_of_truth(estimate - true, true)
    return (estimate - true) * scale


def select_variants(
    available: dict[str, list[str]], requested: list[str] | None, source: str | Path
) -> dict[str, list[str]]:
    """The requested variants (all when ``requested`` is None) with their quantities.

    Raises
    ------
    ValueError
        A requested name is not among the recorded variants; the message
        names the run and lists the variants it holds.
    """
    if requested is None:
        return dict(available)
    unknown = [name for name in requested if name not in available]
    if unknown:
        raise ValueError(
            f"{source}: unknown estimator(s) {', '.join(map(repr, unknown))}; "
            f"the run has: {', '.join(available) or 'none'}"
        )
    return {name: available[name] for name in dict.fromkeys(requested)}


def scored_mask(steps: pd.DataFrame, warmup_s: float) -> np.ndarray:
    """True where t − t_first(truck) ≥ ``warmup_s`` (t_first: the truck's first recorded step)."""
    t = steps["t_s"].to_numpy(dtype=float)
    trucks = Groups([steps["truck_id"]])
    start = -trucks.maxima(-t).to_numpy()[:, 0]
    return t - start[np.maximum(trucks.ids, 0)] >= warmup_s


def add_errors(steps: pd.DataFrame, variants: dict[str, list[str]]) -> pd.DataFrame:
    """``steps`` with one :func:`error_column` per (variant, quantity) added."""
    errors = {error_column(v, q): sample_errors(steps, v, q) for v, qs in variants.items() for q in qs}
    return steps.assign(**errors)


class SampleSums:
    """The per-sample terms behind :func:`accuracy_sums`, computed once and summed over any grouping of the samples.

    Per (variant, quantity) the finite error, per IMM variant its mode
    probability, per pooled metric m its term term_m(e); :meth:`table` sums
    them per group (pandas' group sum, in row order) with the counts of
    finite values, the samples and the distinct trucks.

    Parameters
    ----------
    steps : DataFrame
        Samples with ``truck_id`` and the :func:`error_column` of every (variant, quantity).
    variants : dict
        {variant: [quantity, ...]}.
    """

    def __init__(self, steps: pd.DataFrame, variants: dict[str, list[str]]) -> None:
        rows = pd.RangeIndex(len(steps))
        errors = finite(pd.DataFrame({f"{v}:{q}": steps[error_column(v, q)].to_numpy()
                                      for v, qs in variants.items() for q in qs}, index=rows))
        modes = pd.DataFrame({f"p:{v}": steps[estimate_column(v, MODE_PROBABILITY)].to_numpy()
                              for v in variants if estimate_column(v, MODE_PROBABILITY) in steps.columns}, index=rows)
        terms = pd.DataFrame({f"{name}:{pair}": METRICS[name].term(errors[pair])
                              for name in POOLED_METRICS for pair in errors.columns}, index=rows)
        self.counted = pd.concat([errors, modes], axis=1)
        self.summed = pd.concat([modes, terms], axis=1)
        trucks = steps["truck_id"].astype("category").array
        self.truck_codes, self.n_trucks = np.asarray(trucks.codes, dtype=np.int64), len(trucks.categories)

    def table(self, keys: list) -> pd.DataFrame:
        """The sums per group of ``keys`` (named Series aligned with the samples; a NaN key leaves the sample
        out): the table of :func:`accuracy_sums` with the keys' names as its ``by`` columns."""
        groups = Groups(keys)
        keyed = groups.ids >= 0
        ids = groups.ids[keyed]
        sums = self.summed[keyed].groupby(ids, sort=True).sum()
        sums.index = groups.index
        pairs = np.unique(ids * max(self.n_trucks, 1) + self.truck_codes[keyed])
        counts = pd.DataFrame({"n_samples": np.bincount(ids, minlength=groups.size),
                               "n_trucks": np.bincount(pairs // max(self.n_trucks, 1), minlength=groups.size)},
                              index=groups.index)
        table = pd.concat([counts, groups.counts(self.counted).add_prefix("n:"), sums], axis=1)
        return table.reset_index()


def accuracy_sums(steps: pd.DataFrame, by: list[str], variants: dict[str, list[str]]) -> pd.DataFrame:
    """The sufficient statistics of :func:`accuracy_table` per group of samples (module docstring).

    Parameters
    ----------
    steps, by, variants
        As in :func:`accuracy_table`.

    Returns
    -------
    DataFrame
        One row per group (sorted by ``by``): the ``by`` columns,
        ``n_samples``, ``n_trucks`` and per (variant, quantity) ``n:v:q``
        (finite errors) and per pooled metric m ``m:v:q`` (Σ term_m(e));
        per IMM variant ``n:p:v`` and ``p:v`` (Σp).  :func:`pooled_accuracy`
        turns a list of them into the table.  Several groupings of the same
        samples: :class:`SampleSums`.
    """
    return SampleSums(steps, variants).table([steps[name] for name in by])


def pooled_accuracy(sums: list[pd.DataFrame], by: list[str], variants: dict[str, list[str]]) -> pd.DataFrame:
    """Merge :func:`accuracy_sums` of disjoint sets of trucks and finish them: m = finish_m(Σ term_m / n).

    Returns
    -------
    DataFrame
        The table of :func:`accuracy_table` over all the samples (NaN where a
        group has no finite error of a variant).
    """
    parts = [part for part in sums if len(part)] or sums[:1]
    merged = pd.concat(parts, ignore_index=True).groupby(list(by), observed=True, sort=True).sum()
    table = merged[["n_samples", "n_trucks"]].copy()
    for v, q in [(v, q) for v, qs in variants.items() for q in qs]:
        n = merged[f"n:{v}:{q}"]
        for name in POOLED_METRICS:
            table[metric_column(v, q, name)] = METRICS[name].finish_sums(merged[f"{name}:{v}:{q}"], n)
    for v in [v for v in variants if f"p:{v}" in merged.columns]:
        table[f"{v}.{MODE_PROBABILITY}_mean"] = merged[f"p:{v}"] / merged[f"n:p:{v}"]
    return table.reset_index()


def accuracy_table(steps: pd.DataFrame, by: list[str], variants: dict[str, list[str]]) -> pd.DataFrame:
    """RMSE and bias of every (variant, quantity) per group of samples (formulas in the module docstring).

    Parameters
    ----------
    steps : DataFrame
        Samples with ``truck_id``, the columns ``by`` and the
        :func:`error_column` of every (variant, quantity); a variant with a
        ``<v>.p_kinematic`` column also gets its mean per group.
    by : list of str
        Grouping columns.
    variants : dict
        {variant: [quantity, ...]}.

    Returns
    -------
    DataFrame
        One row per group (sorted by ``by``): the ``by`` columns,
        ``n_samples``, ``n_trucks`` and per (variant, quantity)
        :func:`metric_column` of each pooled metric (``rmse``, ``bias``), plus
        ``<v>.p_kinematic_mean`` for IMM variants.
    """
    return pooled_accuracy([accuracy_sums(steps, by, variants)], by, variants)


def truck_facts(run_dir: Path) -> pd.DataFrame:
    """The run's trips indexed by the id :func:`analysis.rundir.read_steps` gives their rows (``vehicle_id``),
    with ``load_share`` = load / largest payload of its class.

    The largest payload comes from the trip's vType in the scenario's route file.
    """
    trucks = read_trucks(run_dir).set_index("vehicle_id")
    fleet = read_fleet(Scenario.from_dir(Path(run_dir) / SCENARIO_DIR).route_file)
    payload = {entry.vehicle_id: entry.truck.max_payload_kg for entry in fleet.values()}
    trucks["load_share"] = trucks["load_kg"] / trucks.index.map(payload).astype(float)
    return trucks


@dataclass(frozen=True)
class ScoredRun:
    """The scored samples of one run.

    Attributes
    ----------
    run_dir : Path
    steps : DataFrame
        Scored steps: the columns asked for, the estimates, the
        :func:`error_column` of every selected (variant, quantity) and the
        :data:`TRUCK_FACTS` of each step's truck.
    variants : dict
        Selected {variant: [quantity, ...]}.
    """

    run_dir: Path
    steps: pd.DataFrame
    variants: dict[str, list[str]]


def scored_variants(run_dir: str | Path, estimators: list[str] | None = None) -> dict[str, list[str]]:
    """The recorded {variant: [quantity, ...]} that :func:`read_scored` reads (``estimators`` checked as there)."""
    return select_variants(estimate_columns(StepChunks(run_dir).columns), estimators, run_dir)


def read_scored(run_dir: str | Path, columns: list[str], estimators: list[str] | None = None,
                trucks: list[str] | None = None, chunks: StepChunks | None = None,
                facts: pd.DataFrame | None = None) -> ScoredRun:
    """Read a run's scored samples with their errors (module docstring).

    Parameters
    ----------
    run_dir : path
        A run directory (:mod:`analysis.rundir`).
    columns : list of str
        Step columns wanted besides t_s, truck_id, truth and the estimates;
        ``fault.*`` stands for every fault flag recorded.
    estimators : list of str, optional
        Variants to read (default: every variant with a mass or slope output).
    trucks : list of str, optional
        Only these trucks (default: all; :func:`iter_scored` reads a large
        run group by group).  ``truck_class`` and ``route`` are categoricals of
        every class and route of the run (:data:`NAMED_FACTS`), so labels and
        groups made from them agree between groups.
    chunks : StepChunks, optional
        The run's chunks, already opened (default: opened here).
    facts : DataFrame, optional
        :func:`truck_facts` of the run, if at hand.

    Raises
    ------
    FileNotFoundError
        Not a run directory (names the missing file).
    ValueError
        Unknown estimator (lists the recorded ones).
    """
    run_dir = Path(run_dir)
    warmup_s = read_experiment(run_dir)["scoring"]["warmup_s"]
    chunks = StepChunks(run_dir) if chunks is None else chunks
    recorded = chunks.columns
    variants = select_variants(estimate_columns(recorded), estimators, run_dir)
    wanted = ["t_s", "truck_id", true_column("mass_kg"), true_column("slope_rad"), *expand_faults(columns, recorded)]
    wanted += [estimate_column(v, QUANTITIES[q][0]) for v, qs in variants.items() for q in qs]
    modes = [estimate_column(v, MODE_PROBABILITY) for v in variants]
    wanted += [column for column in modes if column in recorded]
    missing = [c for c in dict.fromkeys(wanted) if c not in recorded]
    if missing:
        raise ValueError(f"{run_dir}: step column(s) {', '.join(missing)} not recorded")
    steps = chunks.read(list(dict.fromkeys(wanted)), trucks)
    steps = steps[scored_mask(steps, warmup_s)].reset_index(drop=True) if len(steps) else steps
    facts = truck_facts(run_dir) if facts is None else facts
    ids = steps["truck_id"].astype("category").array  # each fact looked up once per truck, then taken by code
    codes, names = np.asarray(ids.codes), ids.categories.astype(str)
    for name in TRUCK_FACTS:
        per_truck = facts[name].reindex(names)
        if name in NAMED_FACTS:
            categories = sorted(facts[name].unique())
            steps[name] = pd.Categorical.from_codes(pd.Index(categories).get_indexer(per_truck)[codes], categories)
        else:
            steps[name] = per_truck.to_numpy()[codes]
    return ScoredRun(run_dir, add_errors(steps, variants), variants)


def iter_scored(run_dir: str | Path, columns: list[str], estimators: list[str] | None = None,
                max_rows: int | None = None) -> Iterator[ScoredRun]:
    """:func:`read_scored` one truck group at a time (:meth:`analysis.rundir.StepChunks.groups` with ``max_rows``).

    The warm-up mask and the truck facts are per truck, so each piece holds
    exactly its trucks' rows of :func:`read_scored`.  The chunks' footers and
    the truck facts are read once.  A run without recorded steps yields one
    empty piece.
    """
    chunks = StepChunks(run_dir)
    read_experiment(run_dir)  # a missing experiment.json is named before the scenario is looked for
    facts = truck_facts(Path(run_dir))
    for group in chunks.groups(max_rows) or [None]:
        yield read_scored(run_dir, columns, estimators, group, chunks, facts)


class ScoredReader(Protocol):
    """What :func:`scan_scored` feeds: the step columns it wants and what it does with each piece."""

    columns: Sequence[str]

    def add(self, piece: ScoredRun) -> None:
        """Take the scored samples of one truck group."""


def scan_scored(run_dir: str | Path, readers: list[ScoredReader], estimators: list[str] | None = None,
                max_rows: int | None = None) -> None:
    """One pass over a run for several readers: each truck group of :func:`iter_scored` is read once, with the
    union of the readers' ``columns`` and the variants ``estimators``, and handed to every reader's ``add``.

    A reader that wants fewer variants or columns ignores the others: per
    truck the scored rows do not depend on the columns read.
    """
    columns = list(dict.fromkeys(column for reader in readers for column in reader.columns))
    for piece in iter_scored(run_dir, columns, estimators, max_rows):
        for reader in readers:
            reader.add(piece)
