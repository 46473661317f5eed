"""``massgrade map`` over several runs: the accuracy per edge and segment pooled over the runs of one network.

:func:`pooled_map` feeds one :class:`analysis.maps.maps.MapPass` with the scored
samples of every run, each run read one truck group at a time
(:func:`analysis.metrics.samples.scan_scored`, only the map's columns and
variants), so memory stays bounded by a truck group, not by the runs.  The
pooled statistics are those of one run (n, Σe, Σe² per edge and segment; per
truck its bin means), over every truck of every run: a truck is named
``<run_id>/<truck_id>``, so ``n_trucks`` counts the trucks of different runs
apart.  The runs must share the scenario's edges (``scenario/edges.csv``,
byte for byte); a batch directory stands for its complete runs.
"""

from __future__ import annotations

from pathlib import Path

from analysis.maps.maps import MapPass, MapResult, check_map_inputs, run_map
from analysis.maps.segments import SEGMENT_M
from analysis.metrics.samples import ScoredRun, scan_scored
from analysis.rundir import SCENARIO_DIR, expand_run_dirs, is_batch_dir, read_experiment
from sumo_net.scenario import Scenario


class _RunTagged:
    """Hands a :class:`MapPass` the pieces of one run with its trucks renamed ``<run_id>/<truck_id>``."""

    def __init__(self, target: MapPass, run_id: str) -> None:
        self.target, self.run_id, self.columns = target, run_id, target.columns

    def add(self, piece: ScoredRun) -> None:
        steps = piece.steps.copy()
        steps["truck_id"] = steps["truck_id"].astype("category").cat.rename_categories(
            lambda truck: f"{self.run_id}/{truck}")
        self.target.add(ScoredRun(piece.run_dir, steps, piece.variants))


def _same_network(runs: list[Path]) -> None:
    """Raise ValueError naming the first run whose scenario edges differ from the first run's."""
    reference = Scenario.from_dir(runs[0] / SCENARIO_DIR).edges_csv.read_bytes()
    for run in runs[1:]:
        if Scenario.from_dir(run / SCENARIO_DIR).edges_csv.read_bytes() != reference:
            raise ValueError(f"{run / SCENARIO_DIR}: another network than {runs[0]}'s; a pooled map needs runs "
                             "of one network")


def pooled_map(paths: list[str | Path], routes: list[str] | None = None, estimators: list[str] | None = None,
               out_dir: str | Path | None = None, quantity: str = "slope", bin_m: float | None = None,
               metric: str = "rmse", segment_m: float = SEGMENT_M, per_estimator: bool | None = None) -> MapResult:
    """:func:`analysis.maps.maps.run_map` of one run, or the map pooled over several (module docstring).

    Parameters
    ----------
    paths : list of path
        Run directories and batch directories (each for its complete runs).
    out_dir : path, optional
        Default: ``<run>/maps`` for one run, ``<batch>/maps`` for one batch directory; required otherwise.
    routes, estimators, quantity, bin_m, metric, segment_m, per_estimator
        As for :func:`analysis.maps.maps.run_map`; ``estimators`` default to the first run's, and every
        run must have them.

    Raises
    ------
    ValueError
        No run, a run given twice (its run id), runs of different networks, several directories without
        ``out_dir``, an estimator a run lacks, and :func:`analysis.maps.maps.run_map`'s errors.
    """
    runs = expand_run_dirs(paths)
    if not runs:
        raise ValueError(f"{', '.join(map(str, paths))}: no complete run to map")
    if len(paths) == 1 and not is_batch_dir(paths[0]):
        return run_map(runs[0], routes, estimators, out_dir, quantity, bin_m, metric, segment_m, per_estimator)
    if out_dir is None and len(paths) > 1:
        raise ValueError(f"a map pooled over {', '.join(map(str, paths))}: give the output directory (--out)")
    run_ids = {}
    for run in runs:
        check_map_inputs(run, metric, segment_m, bin_m)
        run_id = read_experiment(run)["run_id"]
        if run_id in run_ids:
            raise ValueError(f"{run}: run {run_id} is already in the map ({run_ids[run_id]}): its trucks would "
                             "count twice")
        run_ids[run_id] = run
    _same_network(runs)
    pending = MapPass(runs[0], routes, estimators, quantity, bin_m, segment_m)
    variants = list(pending.tables_.variants) if estimators is None else estimators
    for run_id, run in run_ids.items():
        scan_scored(run, [_RunTagged(pending, run_id)], variants)
    pending.run_id, pending.source = "pooled", f"{len(runs)} runs pooled"
    out = Path(out_dir) if out_dir is not None else Path(paths[0]) / "maps"
    return pending.write(out, metric, per_estimator)
