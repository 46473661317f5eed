"""One experiment from start to scores: scenario, loop, summary, report, all into one run directory.

See :mod:`analysis.rundir.layout` for the layout of the directory written here.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import pyarrow as pa

from analysis.metrics.summary import fleet_table, summarize_run
from analysis.rundir import (
    SCENARIO_DIR, read_experiment, remove_results, vehicle_column, write_experiment, write_run_record, write_summary,
    write_trucks,
)
from runner.experiment.schema import Experiment
from runner.sim.loop import LoopOutcome, simulate
from runner.truck.vehicle import nominal_vehicle
from sumo_net.fleet import FleetEntry, read_fleet
from runner.sim.grade_lookup import GradeMapLookup
from sumo_net.scenario import Scenario
from sumo_net.user_scenario import scenario_for


class ReportError(RuntimeError):
    """The run's report failed after its results were written; the message says how to re-make it."""


@dataclass
class RunResult:
    """Where a run wrote its results and how it ended; ``report``: the files of its report (empty if none)."""

    run_dir: Path
    run_id: str
    outcome: LoopOutcome
    summary: pd.DataFrame
    fleet: pd.DataFrame
    report: list[Path] = dataclasses.field(default_factory=list)


def write_run_report(run_dir: Path, progress: bool) -> list[Path]:
    """:func:`analysis.report.report.write_report` of a finished run; with ``progress`` say so on stderr.

    Raises
    ------
    ReportError
        The report failed (chained to the cause); the run's results stay
        written and the message says how to re-make the report.
    """
    from analysis.report.report import write_report

    try:
        files = write_report(run_dir)
    except Exception as err:  # every cause: the run itself must not be lost with it
        raise ReportError(f"{run_dir}: the run itself is complete (summary.parquet, steps/), but its report failed: "
                          f"{type(err).__name__}: {err}; re-make it with: massgrade report {run_dir}") from err
    if progress:
        print(f"massgrade: wrote {files[0]} and {files[1].name} ({len(files) - 2} figures and tables)", file=sys.stderr)
    return files


def write_run_budget(run_dir: Path, progress: bool) -> list[Path]:
    """The error budget of a finished run (:func:`runner.execute.budget.error_budget`) into ``RUN_DIR/budget/``."""
    from analysis.report.budget import BUDGET_DIR, write_budget
    from runner.execute.budget import error_budget

    budget = error_budget(run_dir, workers=min(4, os.cpu_count() or 1), progress=progress)
    return write_budget(budget.table, run_dir / BUDGET_DIR, read_experiment(run_dir)["run_id"])


def truck_table(fleet: dict[str, FleetEntry]) -> pa.Table:
    """One row per trip of every truck: identity, trip, class, route, load, true mass and the estimators' constants."""
    rows = []
    for vid in sorted(fleet):
        e = fleet[vid]
        rows.append(
            {
                "truck_id": e.truck_id,
                "trip": e.trip,
                "vehicle_id": e.vehicle_id,
                "truck_class": e.truck.name,
                "route": e.route,
                "depart_s": e.depart_s,
                "load_kg": e.load_kg,
                "mass_true_kg": e.mass_kg,
                **{vehicle_column(k): v for k, v in nominal_vehicle(e.truck, e.load_kg).items()},
            }
        )
    return pa.Table.from_pylist(rows)


def _experiment_record(experiment: Experiment) -> dict:
    return {
        "run_id": experiment.run_id,
        "config_hash": experiment.config_hash,
        "grid_point": experiment.grid_point,
        "name": experiment.name,
        "seed": experiment.seed,
        "source": experiment.source,
        "document": experiment.document,
        "run": dataclasses.asdict(experiment.run),
        "scoring": dataclasses.asdict(experiment.scoring),
        "estimators": [dataclasses.asdict(v.resolved()) for v in experiment.estimators],
        "faults": [dataclasses.asdict(f) for f in experiment.faults],
        "driver": dataclasses.asdict(experiment.driver),
        "sensors": dataclasses.asdict(experiment.sensors),
        **({"estimation": dataclasses.asdict(experiment.estimation)} if experiment.estimation.grade_map else {}),
    }


def prepare_scenario(experiment: Experiment, run_dir: Path) -> Scenario:
    """Build the experiment's scenario into ``run_dir/scenario``."""
    return scenario_for(experiment.network, experiment.fleet, experiment.seed, run_dir / SCENARIO_DIR)


def run_experiment(experiment: Experiment, run_dir: Path, progress: bool = True, resume: bool = False) -> RunResult:
    """Build the scenario, drive it, record every step, score the run and write its report.

    Parameters
    ----------
    experiment : Experiment
    run_dir : Path
        Created if missing; an earlier run's files in it are replaced.
    progress : bool
        Progress bar on stderr.
    resume : bool
        Continue a stopped run of the same experiment in ``run_dir`` from its
        latest checkpoint; the summary equals that of an uninterrupted run.

    Raises
    ------
    ReportError
        With ``[run] report = true``: the report failed after the results
        were written (:func:`write_run_report`).
    ValueError
        ``resume`` and ``run_dir`` holds a run of another experiment.
    FileNotFoundError
        ``resume`` and ``run_dir`` holds no run or no usable checkpoint.

    Returns
    -------
    RunResult
        Also when the run was interrupted: then ``outcome.interrupted`` names
        the signal, the summary covers the steps recorded until then and no
        report is written (the resumed run writes it).
    """
    run_dir = Path(run_dir)
    if resume:
        recorded = read_experiment(run_dir)["run_id"]
        if recorded != experiment.run_id:
            raise ValueError(f"{run_dir}: holds run {recorded}, not {experiment.run_id}: cannot resume it with this "
                             "experiment")
        scenario = Scenario.from_dir(run_dir / SCENARIO_DIR)
    else:
        run_dir.mkdir(parents=True, exist_ok=True)
        remove_results(run_dir)  # an earlier run's: not this one's until it ends
        write_experiment(run_dir, _experiment_record(experiment))
        scenario = prepare_scenario(experiment, run_dir)
        if experiment.estimation.grade_map:
            GradeMapLookup.read(experiment.estimation.grade_map).check_edges(scenario.net_file)
    fleet = read_fleet(scenario.route_file)
    if not resume:
        write_trucks(run_dir, truck_table(fleet))
    outcome = simulate(experiment, scenario.sumocfg_file, fleet, run_dir, progress, resume)
    write_run_record(run_dir, run_record(experiment, outcome))
    summary = summarize_run(run_dir)
    write_summary(run_dir, summary)
    if experiment.run.budget and not outcome.interrupted:
        write_run_budget(run_dir, progress)
    report = write_run_report(run_dir, progress) if experiment.run.report and not outcome.interrupted else []
    return RunResult(run_dir, experiment.run_id, outcome, summary, fleet_table(summary), report)


def run_record(experiment: Experiment, outcome: LoopOutcome) -> dict:
    """The ``run.json`` of a run that ended (or was stopped): status, steps, wall time, SUMO trouble."""
    trouble = outcome.trouble
    return {
        "run_id": experiment.run_id,
        "config_hash": experiment.config_hash,
        "status": "interrupted" if outcome.interrupted else "complete",
        "interrupted_by": outcome.interrupted,
        "steps_done": outcome.steps_done,
        "simulated_s": outcome.last_t_s,
        "truck_steps": outcome.truck_steps,
        "wall_s": round(outcome.wall_s, 3),
        "plant_speed_corrections": outcome.plant_speed_corrections,
        "not_departed": outcome.not_departed,
        "sumo_trouble": {**trouble.totals(), "removed_early": len(outcome.removed_early)},
        "trouble_by_truck": {
            "teleports": trouble.teleports,
            "emergency_stops": trouble.emergency_stops,
            "collisions": trouble.collisions,
            "removed_early": sorted(outcome.removed_early),
        },
    }

