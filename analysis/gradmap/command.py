"""``massgrade gradmap``: the fleet's grade map of one or more runs, its accuracy against passes, the learned net.

Into ``out_dir`` (default ``RUN_DIR/gradmap/`` of the first run) :func:`run_gradmap` writes

* ``grade_map.parquet`` — :data:`~analysis.gradmap.gradmap_file.GRADE_MAP_COLUMNS` and
  ``slope_spread_deg``, one row per segment with a measurement (:mod:`analysis.gradmap.fusion`);
* ``biases.csv`` — the fused bias of every trip (deg) and its passes;
* ``passes.csv``, ``passes.png`` — the accuracy against the number of passes
  per route class (:mod:`analysis.gradmap.curve`);
* ``grade_map.nod.xml``, ``grade_map.edg.xml``, ``grade_map.net.xml`` — the
  network with the map's elevation, built by netconvert, and
  ``grade_map.sumocfg`` with the first run's route file, which SUMO runs as it
  is (:mod:`analysis.gradmap.export`);
* ``learned_net.csv`` — per segment the map's, the learned net's and the
  designed slope (deg); ``learned_net_accuracy.csv`` — per route class the
  RMSE of the learned net against the designed truth and against the map;
* ``grade_map_edgedata.xml`` — the map per edge for sumo-gui.

The runs must have driven the same network (the same ``.net.xml`` bytes); a
batch directory stands for its complete runs.
"""

from __future__ import annotations

import hashlib
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.gradmap.curve import ALL_CLASSES, accuracy_against_passes, plot_curve
from analysis.gradmap.export import build_learned_net, net_segment_slopes, write_grade_edgedata
from analysis.gradmap.fusion import FusedMap, FusionSettings, fuse
from analysis.gradmap.gradmap_file import SPREAD_COLUMN, write_grade_map
from analysis.gradmap.network import SEGMENT_M, RoadNetwork, check_segment_length
from analysis.gradmap.passes import SlopeVariant, grade_process_noise, run_observations
from analysis.rundir import (
    EXPERIMENT_FILE, SCENARIO_DIR, SUMMARY_FILE, expand_run_dirs, load_summary, read_experiment, step_columns,
)
from analysis.metrics.summary import estimate_columns
from sumo_net.files import write_csv_atomic
from sumo_net.scenario import Scenario, write_sumocfg

#: The accuracy goal drawn in ``passes.png``, deg RMSE per segment.
GOAL_DEG = 0.1
#: Output file stem of the learned network.
NET_STEM = "grade_map"


@dataclass(frozen=True)
class GradeMapResult:
    """What :func:`run_gradmap` computed and wrote: the map table, the curve, the learned net's accuracy, the files."""

    estimator: str
    grade_map: pd.DataFrame
    curve: pd.DataFrame
    learned: pd.DataFrame
    fused: FusedMap
    files: list[Path]


def slope_variants(run_dir: Path) -> list[str]:
    """The run's recorded slope estimators that also record a variance (what a map can be built from)."""
    columns = set(step_columns(run_dir))
    return [v for v, quantities in estimate_columns(list(columns)).items()
            if "slope" in quantities and f"{v}.slope_var_rad2" in columns]


def choose_estimator(run_dirs: list[Path], requested: str | None) -> str:
    """``requested``, checked in every run, or the slope estimator with the lowest mean per-truck slope RMSE.

    The default leaves out variants that read the true mass (an ablation, not
    what a fleet has).

    Raises
    ------
    ValueError
        A run without slope estimates, or ``requested`` missing from a run;
        the message names the run and lists what it has.
    """
    candidates = None
    for run_dir in run_dirs:
        found = slope_variants(run_dir)
        if not found:
            recorded = ", ".join(estimate_columns(step_columns(run_dir))) or "none"
            raise ValueError(f"{run_dir}: records no slope estimates with a variance (<estimator>.slope_rad and "
                             f".slope_var_rad2); its estimators: {recorded}")
        if requested is not None and requested not in found:
            raise ValueError(f"{run_dir}: unknown estimator {requested!r} (--estimator); its slope estimators: "
                             f"{', '.join(found)}")
        candidates = [v for v in (candidates or found) if v in found]
    if requested is not None:
        return requested
    true_mass = {e["name"] for e in read_experiment(run_dirs[0])["estimators"] if e.get("mass_source") == "true"}
    chosen = [v for v in candidates if v not in true_mass] or candidates
    if not (run_dirs[0] / SUMMARY_FILE).is_file():
        return chosen[0]
    summary = load_summary(run_dirs[0])
    slope = summary[(summary["quantity"] == "slope") & summary["estimator"].isin(chosen)]
    rmse = slope.groupby("estimator")["rmse"].mean()
    return str(rmse.idxmin()) if len(rmse) else chosen[0]


def _scenario(run_dirs: list[Path]) -> Scenario:
    """The runs' common scenario; ValueError when two runs drove different networks."""
    scenarios = [Scenario.from_dir(run / SCENARIO_DIR) for run in run_dirs]
    digests = [hashlib.sha256(s.net_file.read_bytes()).hexdigest() for s in scenarios]
    for run, scenario, digest in zip(run_dirs, scenarios, digests):
        if digest != digests[0]:
            raise ValueError(f"{scenario.net_file}: a different network than {scenarios[0].net_file}; "
                             f"a grade map fuses runs on one network ({run} differs from {run_dirs[0]})")
    return scenarios[0]


def _check_runs(run_dirs: list[Path]) -> None:
    if not run_dirs:
        raise ValueError("no run directories (a batch directory without complete runs?)")
    for run in run_dirs:
        if not (run / EXPERIMENT_FILE).is_file():
            raise FileNotFoundError(f"{run / EXPERIMENT_FILE}: not found (is {run} a massgrade run directory?)")
    names = [str(read_experiment(run).get("run_id")) for run in run_dirs]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"run(s) {', '.join(repeated)} given more than once: their passes would count twice")


def map_table(fused: FusedMap, network: RoadNetwork) -> pd.DataFrame:
    """The ``grade_map.parquet`` table of a fused map (:data:`~analysis.gradmap.gradmap_file.GRADE_MAP_COLUMNS`
    and the spread), in the network's segment order."""
    seg = network.segments.iloc[fused.segments["segment_row"].to_numpy()].reset_index(drop=True)
    return pd.DataFrame({"edge": seg["edge"], "segment_start_m": seg["segment_start_m"],
                         "segment_end_m": seg["segment_end_m"],
                         "slope_deg": np.degrees(fused.segments["slope_rad"].to_numpy()),
                         "slope_std_deg": np.degrees(fused.segments["slope_std_rad"].to_numpy()),
                         "passes": fused.segments["passes"].to_numpy().astype(np.int64),
                         "trucks": fused.segments["trucks"].to_numpy().astype(np.int64),
                         "truth_slope_deg": seg["truth_slope_deg"],
                         SPREAD_COLUMN: np.degrees(fused.segments["spread_rad"].to_numpy())})


def learned_accuracy(network: RoadNetwork, fused: FusedMap,
                     net_slope_rad: np.ndarray) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``learned_net.csv`` (per mapped segment) and ``learned_net_accuracy.csv`` (per route class, RMSE in deg)."""
    rows = fused.segments["segment_row"].to_numpy()
    seg = network.segments.iloc[rows]
    table = pd.DataFrame({"edge": seg["edge"].to_numpy(), "segment_start_m": seg["segment_start_m"].to_numpy(),
                          "segment_end_m": seg["segment_end_m"].to_numpy(),
                          "map_slope_deg": np.degrees(fused.segments["slope_rad"].to_numpy()),
                          "net_slope_deg": np.degrees(net_slope_rad[rows]),
                          "truth_slope_deg": seg["truth_slope_deg"].to_numpy()})
    classed = pd.concat([table.merge(network.edge_classes, on="edge"), table.assign(route_class=ALL_CLASSES)])
    rms = lambda a, b: float(np.sqrt(np.nanmean((a - b) ** 2)))  # noqa: E731
    summary = pd.DataFrame([{"route_class": c, "n_segments": len(g),
                             "net_vs_truth_rmse_deg": rms(g["net_slope_deg"], g["truth_slope_deg"]),
                             "map_vs_truth_rmse_deg": rms(g["map_slope_deg"], g["truth_slope_deg"]),
                             "net_vs_map_rmse_deg": rms(g["net_slope_deg"], g["map_slope_deg"])}
                            for c, g in classed.groupby("route_class", sort=False)])
    return table, summary


def _write_learned_net(scenario: Scenario, network: RoadNetwork, fused: FusedMap,
                       out: Path) -> tuple[list[Path], pd.DataFrame]:
    slope = np.full(len(network.segments), np.nan)
    slope[fused.segments["segment_row"].to_numpy()] = fused.segments["slope_rad"].to_numpy()
    files = list(build_learned_net(scenario.net_file, network, slope, out, NET_STEM))
    route_file = out / scenario.route_file.name
    shutil.copyfile(scenario.route_file, route_file)
    files += [route_file, write_sumocfg(out / f"{NET_STEM}.sumocfg", files[2], route_file, 1)]
    table, summary = learned_accuracy(network, fused, net_segment_slopes(files[2], network))
    files += [write_csv_atomic(table, out / "learned_net.csv"),
              write_csv_atomic(summary, out / "learned_net_accuracy.csv")]
    return files, summary


def run_gradmap(run_dirs: list[str | Path], estimator: str | None = None, segment_m: float = SEGMENT_M,
                out_dir: str | Path | None = None, settings: FusionSettings | None = None) -> GradeMapResult:
    """What ``massgrade gradmap`` does (module docstring).

    Raises
    ------
    FileNotFoundError
        A directory that is not a run (or batch) directory.
    ValueError
        ``segment_m`` not > 0, a run without slope estimates, an unknown
        estimator, runs on different networks, a run given twice, or no pass
        measurement at all.
    """
    segment_m = check_segment_length(segment_m)
    runs = expand_run_dirs([Path(p) for p in run_dirs])
    _check_runs(runs)
    name = choose_estimator(runs, estimator)
    scenario = _scenario(runs)
    settings = settings if settings is not None else FusionSettings()
    network = RoadNetwork.read(scenario.net_file, scenario.truth_csv, scenario.edges_csv, scenario.geometry_csv,
                               segment_m)
    parts = []
    for run in runs:
        meta = read_experiment(run)
        spec = next(e for e in meta["estimators"] if e["name"] == name)
        variant = SlopeVariant(name, grade_process_noise(spec, meta["run"]["step_s"]))
        parts.append(run_observations(run, network, variant))
    observations = pd.concat(parts, ignore_index=True)
    fused = fuse(observations, network, settings)
    out = Path(out_dir) if out_dir is not None else Path(run_dirs[0]) / "gradmap"
    out.mkdir(parents=True, exist_ok=True)
    table = map_table(fused, network)
    biases = fused.biases.assign(bias_deg=np.degrees(fused.biases["bias_rad"]),
                                 bias_std_deg=np.degrees(fused.biases["bias_std_rad"]))
    biases = biases[["trip", "bias_deg", "bias_std_deg", "passes"]]
    curve = accuracy_against_passes(observations, network, fused, settings)
    files = [write_grade_map(table, out / "grade_map.parquet"), write_csv_atomic(biases, out / "biases.csv"),
             write_csv_atomic(curve, out / "passes.csv")]
    plot_curve(curve, GOAL_DEG, f"grade map of {len(runs)} run(s) from {name}: RMSE per {segment_m:g} m segment",
               out / "passes.png")
    files.append(out / "passes.png")
    net_files, learned = _write_learned_net(scenario, network, fused, out)
    files += net_files
    files.append(write_grade_edgedata(table, out / "grade_map_edgedata.xml", f"gradmap-{name}"))
    return GradeMapResult(name, table, curve, learned, fused, files)


def format_result(result: GradeMapResult) -> str:
    """The printed summary: map size, the fitted σs, the curve and the learned net's accuracy."""
    table = result.grade_map
    curve = result.curve.pivot(index="passes", columns="route_class", values="rmse_deg")
    lines = [f"grade map from {result.estimator}: {len(table)} segments of {table['edge'].nunique()} edges, "
             f"{int(table['passes'].sum())} pass measurements, {len(result.fused.biases)} trips",
             f"fitted: per-pass noise σ_e = {np.degrees(result.fused.noise_std_rad):.3f}°, "
             f"trip bias σ_b = {np.degrees(result.fused.bias_std_rad):.3f}°",
             "map RMSE against the designed slope [deg] by passes per segment (rows) and route class:",
             curve.to_string(float_format=lambda x: f"{x:.3f}", na_rep="—"),
             "learned net (netconvert) against the designed slope and the map [deg RMSE]:",
             result.learned.to_string(index=False, float_format=lambda x: f"{x:.3f}")]
    return "\n".join(lines)
