"""``massgrade map``: accuracy per road segment as tables, a SUMO edgeData file and maps.

Into ``RUN_DIR/maps/`` (or ``out_dir``) :func:`run_map` writes

* ``edges.csv`` — per network edge, pooled over every route and truck
  (:attr:`analysis.maps.segments.SegmentAccuracy.network_edges`);
* ``route_edges.csv`` — per (route, edge) with the edge's designed geometry
  (:attr:`analysis.maps.segments.SegmentAccuracy.route_edges`);
* ``segments.csv`` — per (route, ⌊s / L⌋) piece of ``segment_m`` metres
  (:attr:`analysis.maps.segments.SegmentAccuracy.segments`);
* ``edgedata.xml`` — ``edges.csv`` in SUMO's meandata format, for
  ``sumo-gui -n NET --edgedata-files FILE`` (:mod:`analysis.maps.edgedata`);
* ``network_<quantity>_<metric>.png`` — the network coloured by the metric,
  one panel per estimator on one colour scale (:mod:`analysis.maps.network_plot`),
  ``network_<quantity>_<metric>_detail.png`` of the densest part of a network
  more than :data:`analysis.maps.network_plot.WIDE_ASPECT` times wider than high,
  and ``network_<quantity>_<metric>_<estimator>.png`` for each estimator
  asked for by name;
* ``elevation_<route>.png`` — true altitude and slope against what the slope
  estimators imply (:mod:`analysis.maps.elevation`);
* ``along_<route>.png`` — designed slope, the error binned by station
  (bins of ``bin_m``, default the route length / :data:`PROFILE_BINS`; each
  truck's mean error per bin, their median and 10–90 % band over trucks)
  and curvature.

Metrics (``metric``): the map's of :data:`analysis.metrics.registry.COMMAND_METRICS`
— ``rmse``, ``bias``, ``median_truck_p95``, ``n_samples``, ``n_trucks``
(:mod:`analysis.maps.segments`); errors on the registry's relative scale,
degrees (slope) or % of the true mass (mass).  The run is read one truck group at a time
(:class:`MapPass`, :func:`analysis.metrics.samples.scan_scored`, which the report shares with its
condition table); every table and profile is merged exactly across groups.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.maps.along import distance_profile, plot_along
from analysis.maps.edgedata import write_edgedata
from analysis.maps.elevation import plot_elevation, segment_slope_bands
from analysis.maps.network_plot import DETAIL_ASPECT, WIDE_ASPECT, NetworkShapes, plot_network
from analysis.rundir import (
    MANIFEST_FILE, SCENARIO_DIR, chunk_paths, estimate_column, read_experiment, read_manifest,
)
from analysis.maps.segments import COUNT_METRICS, SEGMENT_M, SegmentAccuracy, station_m, truck_bin_means
from analysis.metrics.registry import COUNT_UNITS, METRICS, check_metric
from analysis.metrics.samples import (
    SAMPLE_UNITS, ScoredRun, error_column, metric_column, scan_scored, scored_variants,
)
from sumo_net.files import write_csv_atomic
from sumo_net.scenario import Scenario

#: Default number of station bins per route of the along-route figure.
PROFILE_BINS = 200


@dataclass(frozen=True)
class MapResult:
    """What :func:`run_map` computed and wrote.

    Attributes
    ----------
    edges, route_edges, segments : DataFrame
        The tables of ``edges.csv``, ``route_edges.csv``, ``segments.csv``.
    files : list of Path
        Every written file: the CSVs, ``edgedata.xml``, then the PNGs.
    """

    edges: pd.DataFrame
    route_edges: pd.DataFrame
    segments: pd.DataFrame
    files: list[Path]

    @property
    def pngs(self) -> list[Path]:
        """The written PNGs, in the order written."""
        return [p for p in self.files if p.suffix == ".png"]


def select_routes(available: list[str], requested: list[str] | None, source: str | Path) -> list[str]:
    """The requested routes in the scenario's order (all when ``requested`` is None).

    Raises
    ------
    ValueError
        A route the scenario does not have; the message lists its routes.
    """
    if requested is None:
        return list(available)
    unknown = [r for r in requested if r not in available]
    if unknown:
        raise ValueError(f"{source}: unknown route(s) {', '.join(map(repr, unknown))}; "
                         f"the scenario has: {', '.join(available)}")
    return [r for r in available if r in requested]


def colour_kind(metric: str) -> str:
    """How :func:`analysis.maps.network_plot.colour_scale` shows ``metric``: ``count``, ``signed`` or ``error``."""
    spec = METRICS[metric]
    return "count" if spec.unit in COUNT_UNITS else "signed" if spec.signed else "error"


def estimators_of(variants: dict[str, list[str]], quantity: str, source: Path) -> list[str]:
    """The selected variants that estimate ``quantity`` (the tables hold every selected variant).

    Raises
    ------
    ValueError
        ``quantity`` is unknown, or none of the selected estimators estimates it.
    """
    if quantity not in SAMPLE_UNITS:
        raise ValueError(f"quantity = {quantity!r}: expected one of {', '.join(SAMPLE_UNITS)}")
    chosen = [v for v, qs in variants.items() if quantity in qs]
    if not chosen:
        raise ValueError(f"{source}: none of the estimators {', '.join(variants)} estimates {quantity}")
    return chosen


def _metric_series(table: pd.DataFrame, variant: str, quantity: str, metric: str) -> pd.Series:
    column = metric if metric in COUNT_METRICS else metric_column(variant, quantity, metric)
    values = table[column].astype(float).where(table["n_samples"] > 0)
    return pd.Series(values.to_numpy(), index=table["edge_id"].to_numpy())


def _network_pngs(scenario: Scenario, edges: pd.DataFrame, table: pd.DataFrame, names: list[str], by_name: bool,
                  quantity: str, metric: str, source: str, out: Path) -> list[Path]:
    """The network PNGs of :func:`run_map`: small multiples, their detail, one per estimator named."""
    kind, words = colour_kind(metric), METRICS[metric].label
    unit = SAMPLE_UNITS[quantity]
    label = f"{quantity} {words} [{unit}]" if kind != "count" else words
    shapes = NetworkShapes.read(scenario.net_file)
    ends = {route: (rows["edge_id"].iloc[0], rows["edge_id"].iloc[-1])
            for route, rows in edges.groupby("route", sort=False)}
    stem = f"network_{quantity}_{metric}"
    title = f"{source}: {label} per network edge, over every truck that drove it"
    if kind == "count":  # the same for every estimator: one panel
        panels = {f"{quantity} estimators ({len(names)})": _metric_series(table, names[0], quantity, metric)}
    else:
        panels = {name: _metric_series(table, name, quantity, metric) for name in names}
    _, _, y0, y1 = shapes.extent
    detail = shapes.densest_window(DETAIL_ASPECT * (y1 - y0)) if shapes.aspect > WIDE_ASPECT else None
    written = [plot_network(shapes, panels, kind, label, ends, title, out / f"{stem}.png", mark=detail)]
    if detail is not None:
        written.append(plot_network(shapes, panels, kind, label, ends,
                                    f"{title}\ndetail: x {detail[0] / 1000:.1f}–{detail[1] / 1000:.1f} km, the densest "
                                    "part of the network", out / f"{stem}_detail.png", window=detail))
    if by_name and kind != "count":
        written += [plot_network(shapes, {name: panels[name]}, kind, label, ends, title, out / f"{stem}_{name}.png")
                    for name in names]
    return written


def check_map_inputs(run_dir: Path, metric: str, segment_m: float, bin_m: float | None) -> None:
    """Raise ValueError for a metric the map does not offer, a segment length or station bin (if given) that is
    not > 0 (naming the option), or a run without recorded steps."""
    check_metric(metric, "map")
    for name, length in (("segment_m (--segment-m)", segment_m), ("bin_m (--bin-m)", bin_m)):
        if length is not None and not length > 0:
            raise ValueError(f"{name} = {length!r} must be a length > 0, m")
    if not chunk_paths(run_dir):
        raise ValueError(f"{run_dir / MANIFEST_FILE}: no recorded step chunks (status "
                         f"{read_manifest(run_dir).get('status')!r}); nothing to map")


class RouteProfiles:
    """Per route and estimator, each truck's bin means along the route, collected over groups of trucks.

    Of the slope estimators the estimated slope per segment of ``segment_m``
    (the elevation figures, :func:`analysis.maps.elevation.segment_slope_bands`),
    of the ``plotted`` estimators the error of ``quantity`` per station bin
    of ``widths[route]`` (the along-route figures, :func:`analysis.maps.along.distance_profile`).
    """

    def __init__(self, slope_estimators: list[str], plotted: list[str], quantity: str, segment_m: float,
                 widths: dict[str, float]) -> None:
        self.slope_estimators, self.plotted, self.quantity = slope_estimators, plotted, quantity
        self.segment_m, self.widths = segment_m, widths
        self.slope_means = {(route, v): [] for route in widths for v in slope_estimators}
        self.error_means = {(route, v): [] for route in widths for v in plotted}

    def add(self, steps: pd.DataFrame, s_m: np.ndarray) -> None:
        """Add the scored samples of whole trucks at stations ``s_m``."""
        routes_of = steps["route"]
        ids = steps["truck_id"].astype("category").array
        for route, width in self.widths.items():
            on_route = (routes_of == route).to_numpy()
            for v in self.slope_estimators:
                slope = steps[estimate_column(v, "slope_rad")].to_numpy()[on_route]
                self.slope_means[route, v].append(truck_bin_means(s_m[on_route], slope, ids[on_route], self.segment_m))
            for v in self.plotted:
                self.error_means[route, v].append(truck_bin_means(
                    s_m[on_route], steps[error_column(v, self.quantity)].to_numpy()[on_route], ids[on_route], width))

    def plot(self, route: str, truth: pd.DataFrame, edge_starts_m: np.ndarray, out: Path) -> list[Path]:
        """``elevation_<route>.png`` (when there are slope estimators) and ``along_<route>.png`` into ``out``."""
        written = []
        if self.slope_estimators:
            bands = {v: segment_slope_bands(self.slope_means[route, v], self.segment_m) for v in self.slope_estimators}
            written.append(plot_elevation(route, truth, bands, self.segment_m, out / f"elevation_{route}.png"))
        profiles = {v: distance_profile(self.error_means[route, v], self.widths[route]) for v in self.plotted}
        written.append(plot_along(route, truth, edge_starts_m, profiles, self.quantity, out / f"along_{route}.png"))
        return written


class MapPass:
    """The per-group part of :func:`run_map`: the segment tables and the route profiles, truck group by truck group.

    A :class:`analysis.metrics.samples.ScoredReader` (:func:`analysis.metrics.samples.scan_scored`); the
    parameters are :func:`run_map`'s, :meth:`write` writes the maps.  ``run_id`` (the edgeData id) and
    ``source`` (what the network titles name, ``run <run_id>``) may be set before :meth:`write`; the scenario,
    the steps' edges and stations are ``run_dir``'s.
    """

    columns = ("edge", "lane_pos_m")

    def __init__(self, run_dir: Path, routes: list[str] | None = None, estimators: list[str] | None = None,
                 quantity: str = "slope", bin_m: float | None = None, segment_m: float = SEGMENT_M) -> None:
        self.run_dir, self.quantity, self.estimators = Path(run_dir), quantity, estimators
        variants = scored_variants(self.run_dir, estimators)
        self.plotted = estimators_of(variants, quantity, self.run_dir)
        self.scenario = Scenario.from_dir(self.run_dir / SCENARIO_DIR)
        self.routes = select_routes(list(self.scenario.routes), routes, self.scenario.edges_csv)
        self.truth, edges = pd.read_csv(self.scenario.truth_csv), pd.read_csv(self.scenario.edges_csv)
        self.edges = edges[edges["route"].isin(self.routes)]
        widths = {route: bin_m if bin_m is not None else np.ptp(self.truth.loc[self.truth["route"] == route,
                                                                                  "s_m"].to_numpy()) / PROFILE_BINS
                  for route in self.routes}
        self.tables_ = SegmentAccuracy(self.edges, variants, segment_m)
        self.profiles_ = RouteProfiles([v for v, qs in variants.items() if "slope" in qs], self.plotted, quantity,
                                       segment_m, widths)
        self.n_scored_ = 0
        self.run_id = read_experiment(self.run_dir).get("run_id", self.run_dir.name)
        self.source = f"run {self.run_id}"

    def add(self, piece: ScoredRun) -> None:
        """Add one truck group's scored samples on the chosen routes."""
        steps = piece.steps[piece.steps["route"].isin(self.routes)].reset_index(drop=True)
        s = station_m(steps, self.truth)
        self.tables_.add(steps, s)
        self.profiles_.add(steps, s)
        self.n_scored_ += len(piece.steps)

    def write(self, out_dir: str | Path | None = None, metric: str = "rmse",
              per_estimator: bool | None = None) -> MapResult:
        """Write the tables, the edgeData file and the PNGs of the groups added (:func:`run_map`)."""
        if not self.n_scored_:
            raise ValueError(f"{self.run_dir}: no scored samples (no recorded step after the warm-up); nothing to map")
        tables = {"edges.csv": self.tables_.network_edges, "route_edges.csv": self.tables_.route_edges,
                  "segments.csv": self.tables_.segments}
        out = Path(out_dir) if out_dir is not None else self.run_dir / "maps"
        out.mkdir(parents=True, exist_ok=True)
        written = [write_csv_atomic(table, out / name) for name, table in tables.items()]
        manifest = read_manifest(self.run_dir)
        written.append(write_edgedata(tables["edges.csv"], out / "edgedata.xml", 0.0, float(manifest["last_t_s"]),
                                      self.run_id, float(manifest["step_s"]) * int(manifest["record_every"])))
        by_name = self.estimators is not None if per_estimator is None else per_estimator
        written += _network_pngs(self.scenario, self.edges, tables["edges.csv"], self.plotted, by_name,
                                 self.quantity, metric, self.source, out)
        for route in self.routes:
            written += self.profiles_.plot(route, self.truth[self.truth["route"] == route],
                                           self.edges.loc[self.edges["route"] == route, "s_start_m"].to_numpy(), out)
        return MapResult(tables["edges.csv"], tables["route_edges.csv"], tables["segments.csv"], written)


def run_map(
    run_dir: str | Path,
    routes: list[str] | None = None,
    estimators: list[str] | None = None,
    out_dir: str | Path | None = None,
    quantity: str = "slope",
    bin_m: float | None = None,
    metric: str = "rmse",
    segment_m: float = SEGMENT_M,
    per_estimator: bool | None = None,
) -> MapResult:
    """What ``massgrade map`` does: the tables, the edgeData file and the PNGs (module docstring).

    Parameters
    ----------
    run_dir : path
    routes, estimators : list of str, optional
        Default: every route of the scenario, every estimator of the run.
        The tables hold every selected estimator; the network and
        along-route PNGs those that estimate ``quantity``, the elevation
        profiles those that estimate slope.
    out_dir : path, optional
        Default ``<run_dir>/maps``.
    quantity : {"slope", "mass"}
        What the PNGs show (the tables and edgeData hold both).
    bin_m : float, optional
        Station bin of the along-route figure, m (default: route length / :data:`PROFILE_BINS`).
    metric : str
        What colours the network (a metric the map offers, :data:`analysis.metrics.registry.COMMAND_METRICS`).
    segment_m : float
        Segment length of ``segments.csv`` and the elevation profiles, m.
    per_estimator : bool, optional
        Also one network PNG per estimator (default: when ``estimators`` are named).

    Raises
    ------
    FileNotFoundError
        Not a run directory (names the missing file).
    ValueError
        Unknown route, estimator, quantity or metric (the message lists what
        there is), no selected estimator of ``quantity``, a ``segment_m`` or
        ``bin_m`` that is not > 0, or a run without recorded or scored samples.
    """
    run_dir = Path(run_dir)
    check_map_inputs(run_dir, metric, segment_m, bin_m)
    pending = MapPass(run_dir, routes, estimators, quantity, bin_m, segment_m)
    scan_scored(run_dir, [pending], estimators)
    return pending.write(out_dir, metric, per_estimator)


def write_maps(run_dir: str | Path, out_dir: str | Path | None = None, estimators: list[str] | None = None,
               metric: str = "rmse", quantity: str = "slope", per_estimator: bool = False) -> list[Path]:
    """The maps of a run for a report: :func:`run_map` (every route, default segments); returns the PNGs it wrote.

    Without ``per_estimator`` the network is drawn only as small multiples
    (and their detail), not once more per estimator.
    """
    return run_map(run_dir, estimators=estimators, out_dir=out_dir, quantity=quantity, metric=metric,
                   per_estimator=per_estimator).pngs


def format_edge_table(table: pd.DataFrame, quantity: str = "slope") -> str:
    """The per-network-edge table as text: counts, grade, radius and each estimator's RMSE of ``quantity``.

    The columns are headed by the estimator's name under a title line naming
    the metric and unit; the CSV holds every metric.
    """
    suffix = metric_column("", quantity, "rmse")
    rmse = {c: c[: -len(suffix)] for c in table.columns if c.endswith(suffix)}
    shown = table[["edge_id", "routes", "n_samples", "n_trucks", "mean_abs_grade_pct", "min_radius_m", *rmse]]
    text = shown.rename(columns=rmse).to_string(index=False, float_format=lambda x: f"{x:.2f}", na_rep="—")
    return f"{quantity} RMSE [{SAMPLE_UNITS[quantity]}] per network edge, per estimator:\n{text}"
