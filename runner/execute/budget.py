"""The error budget of a recorded run: each estimator's error by sensor error source, and its floors.

A *source* is a group of the sensor configuration (``torque``, ``wheel``,
``accelerometer``, ...; :data:`runner.truck.sensor_config.ERROR_GROUPS`),
one member of a group (``torque.gain``), ``faults`` (every injected
fault) or one of its members ``faults.<kind>`` (the injected faults of one
kind of :data:`runner.truck.faults.KINDS`).  For every source the run's
frames are re-synthesized without SUMO (:mod:`runner.execute.resynthesis`)
twice — with that source off and every other error as recorded (*without*),
and with only that source on (*only*) — and the estimator variants are run
on them (:class:`runner.logs.frames.FrameStepper`), each case in a process
of a pool; each process reads the run once (:class:`RecordedRun`) for all
its cases.  Per case and variant the score is the fleet
mean over trips of the per-trip RMSE after the warm-up, scored as the run's
summary scores it (:func:`analysis.metrics.summary.score_steps`): mass in
% of the true mass (``rmse_pct``), slope in degrees.

Two cases more: ``all`` (the run's own sensors and faults; its score equals
the run's summary, a check of the re-synthesis) and ``none`` (every error
off, no faults: the model floor, what the estimator's own model and tuning
leave).

A source is *off* when its fields take the values of the ``perfect`` preset
(zero error; the wheel speed valid at any speed; no chassis pitch).  The
default sources are the groups whose errors are not already off in the run
and whose sensor the trucks have, then ``faults`` if the run injected any.
Model terms an estimator lacks (rotating inertia, cornering drag, v_y·r_z)
are truth, not sensor errors: the budget cannot switch them without a new
SUMO run and does not offer them.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from analysis.metrics.summary import QUANTITIES, estimate_columns, score_steps
from analysis.rundir import (
    SUMMARY_FILE, chunk_paths, estimate_column, is_run_dir, load_summary, read_experiment, read_trucks, true_column,
)
from estimators.bank import VariantSpec
from estimators.plugins import plugin_dirs, use_plugin_dirs
from estimators.registry import estimator_class
from runner.execute.floors import FloorInputs, fleet_floors
from runner.execute.replay import recorded_variants, run_stepper
from runner.execute.resynthesis import (
    RecordedTruth, SensorSetup, check_resynthesizable, read_truth, recorded_setup, synthesize_chunks,
)
from runner.truck.faults import KINDS, FaultSpec
from runner.truck.sensor_config import ERROR_GROUPS, GROUP_CHANNEL, PRESETS, error_source_fields, with_errors

#: The source name of the injected faults.
FAULTS = "faults"
#: The reserved cases: every error as recorded, and every error off.
ALL, NONE = "all", "none"
#: The budget's score per quantity: the summary's per-trip metric and its unit.
SCORE = {"mass": ("rmse_pct", "%"), "slope": ("rmse", "deg")}


@dataclass(frozen=True)
class BudgetCase:
    """One re-synthesis: the source it is about, ``"without"`` / ``"only"`` (or the reserved case) and its setup."""

    source: str
    mode: str
    setup: SensorSetup


def known_sources(setup: SensorSetup) -> list[str]:
    """Every source name a budget of this run accepts: groups, their members, ``faults`` and its members
    ``faults.<kind>`` (:data:`runner.truck.faults.KINDS`) of the kinds the run injects."""
    names = [name for g, members in ERROR_GROUPS.items() for name in (g, *(f"{g}.{m}" for m in members))]
    kinds = [f"{FAULTS}.{kind}" for kind in KINDS if any(spec.kind == kind for spec in setup.faults)]
    return names + ([FAULTS, *kinds] if setup.faults else [])


def default_sources(setup: SensorSetup) -> list[str]:
    """The groups with an error that is on in the run and a sensor the trucks have, then ``faults``."""
    perfect, config = PRESETS["perfect"], setup.sensors
    groups = [g for g in ERROR_GROUPS if getattr(config, GROUP_CHANNEL.get(g, ""), True)
              and any(getattr(config, f) != getattr(perfect, f) for f in error_source_fields(g))]
    return groups + ([FAULTS] if setup.faults else [])


def check_sources(setup: SensorSetup, sources: Sequence[str]) -> list[str]:
    """``sources`` validated (ValueError listing the known ones for an unknown name), duplicates dropped."""
    known = known_sources(setup)
    for source in sources:
        if source not in known:
            raise ValueError(f"--source {source!r}: not an error source of this run; known: {', '.join(known)}")
    return list(dict.fromkeys(sources))


def source_faults(setup: SensorSetup, source: str) -> set[FaultSpec]:
    """The run's fault specs a source covers: all for ``faults``, those of the kind for ``faults.<kind>``."""
    group, _, kind = source.partition(".")
    if group != FAULTS:
        return set()
    return {spec for spec in setup.faults if not kind or spec.kind == kind}


def faults_on(setup: SensorSetup, on: set[FaultSpec]) -> tuple[FaultSpec, ...]:
    """The run's fault specs with those not in ``on`` switched off (no truck selected) in their place.

    A spec keeps its position because the injector seeds each spec's truck selection, rate events and
    burst noise by it.
    """
    return tuple(spec if spec in on else dataclasses.replace(spec, share=0.0, truck_ids=())
                 for spec in setup.faults)


def budget_cases(setup: SensorSetup, sources: Sequence[str]) -> list[BudgetCase]:
    """The ``all`` and ``none`` cases, then per source its ``without`` and ``only`` case."""
    every = {f for g in ERROR_GROUPS for f in error_source_fields(g)}

    def case(source: str, mode: str, on: set[str], faults: set[FaultSpec]) -> BudgetCase:
        return BudgetCase(source, mode, dataclasses.replace(setup, sensors=with_errors(setup.sensors, on),
                                                            faults=faults_on(setup, faults)))

    cases = [BudgetCase(ALL, ALL, setup), case(NONE, NONE, set(), set())]
    for source in sources:
        faults = source_faults(setup, source)
        fields_ = set() if source.partition(".")[0] == FAULTS else set(error_source_fields(source))
        cases.append(case(source, "without", every - fields_, set(setup.faults) - faults))
        cases.append(case(source, "only", fields_, faults))
    return cases


def select_variants(meta: dict, names: Sequence[str] | None) -> tuple[list[VariantSpec], list[str]]:
    """(the variants to step: the requested ones and the mass variants they take their mass from, the requested).

    Raises
    ------
    ValueError
        A name that is not a variant of the run; the message lists them.
    """
    recorded = recorded_variants(meta)
    by_name = {v.name: v for v in recorded}
    requested = list(dict.fromkeys(names)) if names else list(by_name)
    for name in requested:
        if name not in by_name:
            raise ValueError(f"--estimator {name!r}: not a variant of this run; its variants: {', '.join(by_name)}")
    needed, todo = set(), list(requested)
    while todo:
        name = todo.pop()
        if name not in needed:
            needed.add(name)
            source = by_name[name].mass_source
            if estimator_class(by_name[name].kind).needs_mass and source in by_name:
                todo.append(source)
    return [v for v in recorded if v.name in needed], requested


@dataclass(frozen=True)
class RecordedRun:
    """What every case of a budget reads of the run, read once per process: its record, trucks and truth."""

    meta: dict
    trucks: pd.DataFrame
    truth: RecordedTruth

    @classmethod
    def read(cls, run_dir: Path) -> RecordedRun:
        """The run's ``experiment.json``, truck table and recorded truth (:func:`read_truth`)."""
        return cls(read_experiment(run_dir), read_trucks(run_dir), read_truth(run_dir))


def evaluate_case(run: RecordedRun, case: BudgetCase, variants: list[VariantSpec], floors: bool) -> tuple:
    """Re-synthesize one case, step ``variants`` on it and score it.

    Returns
    -------
    tuple
        (case, per-trip scores of :func:`analysis.metrics.summary.score_steps`, floors or None): the floors
        (:func:`runner.execute.floors.fleet_floors`) of the case's frames when ``floors``.
    """
    meta, trucks = run.meta, run.trucks
    stepper, _ = run_stepper(meta, trucks, variants)
    vehicle_ids = trucks["vehicle_id"].astype(str).to_numpy()
    wanted = estimate_columns(list(stepper.columns))
    keep = [estimate_column(v, QUANTITIES[q][0]) for v, qs in wanted.items() for q in qs]
    updated = [c for v in wanted if (c := estimate_column(v, "updated")) in stepper.columns]
    parts, floor_parts = [], []
    for chunk in synthesize_chunks(run.truth, case.setup):
        table, codes = chunk.table, chunk.codes
        estimates = stepper.step_rows(table["t_s"].to_numpy(), meta["run"]["step_s"], table["slot"].to_numpy(),
                                      codes, chunk.signals)
        part = {"t_s": table["t_s"].to_numpy(), "code": codes,
                **{c: table[c].to_numpy() for c in (true_column("mass_kg"), true_column("slope_rad"))},
                **{c: estimates[c] for c in keep}}
        parts.append(pd.DataFrame(part))
        if floors:
            floor_parts.append(FloorInputs.of_chunk(codes, chunk, stepper, {c: estimates[c] for c in updated}))
    steps = pd.concat(parts, ignore_index=True)
    steps.insert(1, "truck_id", pd.Categorical.from_codes(steps.pop("code"), categories=vehicle_ids))
    kinds = {v.name: v.kind for v in variants}
    scores = score_steps(steps, wanted, kinds, meta["scoring"], trucks.set_index("vehicle_id"),
                         metrics=tuple(metric for metric, _ in SCORE.values()))
    floor = None
    if floors:
        config = case.setup.sensors
        wheel_var = max(config.wheel_speed_noise_mps**2 + config.wheel_speed_resolution_mps**2 / 12.0, 1e-8)
        floor = fleet_floors(FloorInputs.concat(floor_parts), wanted, meta["run"]["step_s"], wheel_var,
                             meta["scoring"]["warmup_s"])
    return case, scores, floor


#: The run a pool process evaluates its cases on (:func:`_start_worker`).
_WORKER_RUN: list[RecordedRun] = []


def _start_worker(run_dir: Path, plugins: tuple[str, ...]) -> None:
    """Pool initializer: the user's plugin folders, then the run read once for every case of this process."""
    use_plugin_dirs(plugins)
    _WORKER_RUN[:] = [RecordedRun.read(run_dir)]


def _evaluate_in_worker(case: BudgetCase, variants: list[VariantSpec], floors: bool) -> tuple:
    """:func:`evaluate_case` on the process's run."""
    return evaluate_case(_WORKER_RUN[0], case, variants, floors)


def fleet_scores(per_trip: pd.DataFrame) -> pd.Series:
    """Per (estimator, quantity): the mean over trips of the :data:`SCORE` metric (finite values only)."""
    values = {}
    for (estimator, quantity), group in per_trip.groupby(["estimator", "quantity"], sort=False):
        x = group[SCORE[quantity][0]].to_numpy(dtype=float)
        x = x[np.isfinite(x)]
        values[(estimator, quantity)] = x.mean() if x.size else np.nan
    return pd.Series(values, dtype=float)


def _run_cases(run_dir: Path, cases: list[BudgetCase], variants: list[VariantSpec], workers: int,
               progress: bool) -> dict:
    """{(source, mode): (fleet scores, floors or None)} of every case, in a spawned process pool."""
    results = {}
    bar = tqdm(total=len(cases), unit="case", disable=not progress, dynamic_ncols=True)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max(1, min(workers, len(cases))), mp_context=context, initializer=_start_worker,
                             initargs=(run_dir, tuple(plugin_dirs()))) as pool:
        futures = [pool.submit(_evaluate_in_worker, case, variants, case.mode == ALL) for case in cases]
        for future in as_completed(futures):
            case, scores, floor = future.result()
            results[(case.source, case.mode)] = (fleet_scores(scores), floor)
            bar.set_postfix_str(f"{case.source}: {case.mode}", refresh=False)
            bar.update()
    bar.close()
    return results


def check_run(run_dir: Path) -> None:
    """FileNotFoundError unless ``run_dir`` is a run directory with recorded steps and a summary."""
    if not is_run_dir(run_dir):
        raise FileNotFoundError(f"{run_dir}: not a run directory (no experiment.json)")
    if not chunk_paths(run_dir) or not (run_dir / SUMMARY_FILE).is_file():
        raise FileNotFoundError(f"{run_dir}: the run has no results (no recorded steps or no {SUMMARY_FILE}): "
                                "finish it with massgrade run --resume, or run it again")


@dataclass(frozen=True)
class Budget:
    """A run's error budget.

    Attributes
    ----------
    table : DataFrame
        The ``budget.csv`` rows (:func:`budget_table`).
    sources : list of str
    summary_check : bool
        The ``all`` row equals the fleet means of the run's ``summary.parquet``.
    """

    table: pd.DataFrame
    sources: list[str]
    summary_check: bool


def budget_table(results: dict, sources: list[str], requested: list[str]) -> pd.DataFrame:
    """The ``budget.csv`` table: per requested estimator and quantity, the ``all`` and ``none`` rows, then sources.

    Columns ``estimator, quantity, source, rmse_all, rmse_without, rmse_only, unit, floor_rmse, efficiency``;
    the reserved rows read as sources: ``all`` (without it: ``none``; only it: ``all``) and ``none`` (without
    it: ``all``; only it: ``none``).
    """
    every, floors = results[(ALL, ALL)]
    nothing = results[(NONE, NONE)][0]
    rows = []
    for estimator, quantity in every.index:
        if estimator not in requested:
            continue
        key, floor = (estimator, quantity), floors.get((estimator, quantity), np.nan)
        base = {"estimator": estimator, "quantity": quantity, "rmse_all": every[key], "unit": SCORE[quantity][1],
                "floor_rmse": floor, "efficiency": every[key] / floor if floor > 0 else np.nan}
        rows.append({**base, "source": ALL, "rmse_without": nothing[key], "rmse_only": every[key]})
        rows.append({**base, "source": NONE, "rmse_without": every[key], "rmse_only": nothing[key]})
        for source in sources:
            rows.append({**base, "source": source, "rmse_without": results[(source, "without")][0][key],
                         "rmse_only": results[(source, "only")][0][key]})
    columns = ["estimator", "quantity", "source", "rmse_all", "rmse_without", "rmse_only", "unit", "floor_rmse",
               "efficiency"]
    return pd.DataFrame(rows, columns=columns)


def error_budget(run_dir: str | Path, estimators: Sequence[str] | None = None, sources: Sequence[str] | None = None,
                 workers: int = 1, progress: bool = True) -> Budget:
    """The error budget of a run (module docstring).

    Parameters
    ----------
    run_dir : path
        A finished run recorded with ``record_every = 1``.
    estimators : sequence of str, optional
        Variants of the run (default all).
    sources : sequence of str, optional
        Error sources (default :func:`default_sources`).
    workers : int
        Processes of the pool the cases run in.
    progress : bool
        A progress bar across the cases on stderr.

    Raises
    ------
    FileNotFoundError
        Not a run directory, or one without results.
    ValueError
        An unknown estimator or source (the message lists the known ones), or a run that cannot be
        re-synthesized (:class:`runner.logs.frames.LogError`).
    """
    run_dir = Path(run_dir)
    check_run(run_dir)
    check_resynthesizable(run_dir)
    meta = read_experiment(run_dir)
    setup = recorded_setup(run_dir)
    sources = check_sources(setup, sources) if sources else default_sources(setup)
    variants, requested = select_variants(meta, estimators)
    cases = budget_cases(setup, sources)
    results = _run_cases(run_dir, cases, variants, workers, progress)
    table = budget_table(results, sources, requested)
    recorded = fleet_scores(load_summary(run_dir))
    own = results[(ALL, ALL)][0]
    check = all(recorded[key] == own[key] or (np.isnan(own[key]) and np.isnan(recorded[key]))
                for key in own.index if key[0] in requested)
    return Budget(table, sources, check)
