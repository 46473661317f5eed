"""Accuracy per road segment: per network edge, per (route, edge) and per fixed-length piece of a route.

Every scored sample (:mod:`analysis.metrics.samples`) is placed on its truck's route:
its station s (horizontal distance from the route start, m) is interpolated
in the scenario's truth table (:mod:`sumo_net.truth`) from the SUMO lane
position p on its edge,

    s = interp(p; edge_pos_m(route, edge), s_m(route, edge)),

and samples on an edge that is not part of their route's table (SUMO
junction-internal lanes) are left out.  Three groupings of the samples, each
over every truck that drove there:

* **network edge** — one row per edge id of the scenario: an edge that two
  routes share is one piece of road, so its samples are pooled;
* **route edge** — one row per (route, edge) in driving order, beside the
  edge's designed geometry;
* **segment** — one row per (route, j) with j = ⌊s / L⌋, the piece
  [j·L, (j+1)·L) of the route (L = ``length_m``, default 50 m).

Per group G and (variant, quantity), with e_k the per-sample error
(degrees for slope, % of the true mass for mass):

    RMSE_G = √( Σ_{k∈G} e_k² / n_G ),   bias_G = Σ_{k∈G} e_k / n_G,
    median_truck_p95_G = median over the trucks t in G of P95_{k∈G,t} |e_k|

(P95: the 95th percentile, linear interpolation, of one truck's samples in
G; trucks are the independent units, and a per-truck statistic stays exact
when the run is read in truck groups), and n_samples, n_trucks
(:func:`analysis.metrics.samples.accuracy_table`).  Because every mapped sample
falls in exactly one segment of its route, Σ_j n_j · RMSE_j² = n · RMSE² of
the route's pooled samples.

:class:`SegmentAccuracy` collects the three tables over the truck groups of
a run (:func:`analysis.metrics.samples.iter_scored`); :func:`truck_bin_means` and
:func:`quantiles_over_trucks` give profiles along a route as quantiles over
trucks of each truck's mean per station bin.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.metrics.errors import ErrorColumns
from analysis.metrics.group_means import Groups
from analysis.metrics.registry import COUNT_UNITS, METRICS, metrics_of
from analysis.metrics.samples import SampleSums, error_column, metric_column, pooled_accuracy

#: Error metrics per group (the map's metrics of :mod:`analysis.metrics.registry` that are not counts).
ERROR_METRICS = tuple(n for n in metrics_of("map") if METRICS[n].unit not in COUNT_UNITS)
#: Of those, the statistics over the group's trucks of a per-truck metric (``median_truck_p95``).
ACROSS_TRUCK_METRICS = tuple(n for n in ERROR_METRICS if METRICS[n].across_trucks)
#: Count columns per group (the same for every estimator).
COUNT_METRICS = tuple(n for n in metrics_of("map") if METRICS[n].unit in COUNT_UNITS)
#: Default length of a route segment, m.
SEGMENT_M = 50.0
#: Designed-geometry columns of the scenario's edges table carried into the edge tables.
EDGE_GEOMETRY = ("road", "s_start_m", "s_end_m", "length_m", "mean_abs_grade_pct", "max_abs_grade_pct",
                 "min_radius_m", "curve_share")
#: Geometry of a network edge (the same on every route through it).
NETWORK_EDGE_GEOMETRY = ("road", "length_m", "mean_abs_grade_pct", "max_abs_grade_pct", "min_radius_m", "curve_share")


def station_m(steps: pd.DataFrame, truth: pd.DataFrame) -> np.ndarray:
    """Station s of every sample along its route (formula in the module docstring); NaN off the route's edges.

    Parameters
    ----------
    steps : DataFrame
        Samples with ``route``, ``edge`` and ``lane_pos_m``.
    truth : DataFrame
        The scenario's truth table (``route``, ``edge_id``, ``edge_pos_m``, ``s_m``).
    """
    s = np.full(len(steps), np.nan)
    lane_pos = steps["lane_pos_m"].to_numpy(dtype=float)
    tables = {key: group for key, group in truth.groupby(["route", "edge_id"], sort=False)}
    pieces = Groups([steps["route"], steps["edge"]])
    rows, starts = pieces.rows_by_group()
    ends = np.r_[starts[1:], rows.size]
    for (route, edge), start, end in zip(pieces.index, starts, ends):
        table = tables.get((str(route), str(edge)))
        if table is not None:
            on = rows[start:end]
            s[on] = np.interp(lane_pos[on], table["edge_pos_m"].to_numpy(), table["s_m"].to_numpy())
    return s


class PieceErrors:
    """The errors of one set of whole trucks' samples, prepared once for :func:`grouped_sums` by several groupings:
    their pooled sums' terms (:class:`analysis.metrics.samples.SampleSums`) and |e| sorted
    (:class:`analysis.metrics.errors.ErrorColumns`).

    Parameters
    ----------
    steps : DataFrame
        Samples with ``truck_id`` and the :func:`analysis.metrics.samples.error_column` of every (variant, quantity).
    variants : dict
        {variant: [quantity, ...]}.
    """

    def __init__(self, steps: pd.DataFrame, variants: dict[str, list[str]]) -> None:
        self.pairs = [(v, q) for v, qs in variants.items() for q in qs]
        self.errors = ErrorColumns(pd.DataFrame({pair: steps[error_column(*pair)].to_numpy() for pair in self.pairs}))
        self.sums = SampleSums(steps, variants)
        self.truck = steps["truck_id"].rename("truck_id").reset_index(drop=True)

    def grouped_sums(self, keys: dict[str, object], dtypes: dict[str, object]) -> tuple[pd.DataFrame, pd.DataFrame]:
        """:func:`grouped_sums` by ``keys`` ({column: per-sample key}, a NaN key leaving the sample out), the key
        columns of both tables cast to ``dtypes``."""
        named = [pd.Series(np.asarray(key) if not isinstance(key, pd.Categorical) else key, name=name)
                 for name, key in keys.items()]
        by_truck = Groups([*named, self.truck])
        tables = []
        for name in ACROSS_TRUCK_METRICS:
            per_truck = METRICS[METRICS[name].source].per_group(self.errors, by_truck)
            per_truck.columns = [metric_column(v, q, name) for v, q in self.pairs]
            tables.append(per_truck)
        per_truck = pd.concat(tables, axis=1).reset_index()
        sums = self.sums.table(named)
        for table in (sums, per_truck):
            for column, dtype in {**dtypes, "truck_id": str}.items():
                if column in table.columns:
                    table[column] = table[column].astype(dtype)
        return sums, per_truck


def grouped_sums(steps: pd.DataFrame, by: list[str],
                 variants: dict[str, list[str]]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """What :func:`grouped_accuracy` merges from one set of whole trucks.

    Returns
    -------
    (DataFrame, DataFrame)
        :func:`analysis.metrics.samples.accuracy_sums` by ``by``, and per (``by``,
        truck) the source metric (``p95_abs_error``) of every
        :data:`ACROSS_TRUCK_METRICS` entry m and (variant, quantity), in the
        column :func:`analysis.metrics.samples.metric_column` of m.  Several
        groupings of the same samples: :meth:`PieceErrors.grouped_sums`.
    """
    keys = {name: steps[name].array if isinstance(steps[name].dtype, pd.CategoricalDtype) else steps[name].to_numpy()
            for name in by}
    return PieceErrors(steps, variants).grouped_sums(keys, {name: steps[name].dtype for name in by})


def grouped_accuracy(parts: list[tuple[pd.DataFrame, pd.DataFrame]], by: list[str],
                     variants: dict[str, list[str]]) -> pd.DataFrame:
    """The accuracy per group of the :func:`grouped_sums` of disjoint sets of trucks.

    Returns
    -------
    DataFrame
        One row per group (sorted by ``by``): the ``by`` columns,
        n_samples, n_trucks and per (variant, quantity) the :data:`ERROR_METRICS`
        (module docstring): the pooled ones from the merged sums, each
        :data:`ACROSS_TRUCK_METRICS` entry as its statistic over the trucks.
    """
    pairs = [(v, q) for v, qs in variants.items() for q in qs]
    table = pooled_accuracy([sums for sums, _ in parts], by, variants)
    per_truck = pd.concat([truck_values for _, truck_values in parts], ignore_index=True)
    for name in ACROSS_TRUCK_METRICS:
        grouped = per_truck[[*by, *(metric_column(v, q, name) for v, q in pairs)]].groupby(list(by), sort=True)
        table = table.merge(getattr(grouped, METRICS[name].across_trucks)().reset_index(), on=list(by), how="left")
    ordered = [metric_column(v, q, m) for v, q in pairs for m in ERROR_METRICS]
    return table[[c for c in table.columns if c not in ordered] + ordered]


def _named(values: pd.Series) -> pd.Categorical:
    """Per-sample names as a categorical with sorted categories: its groups come in the names' order."""
    names = values.astype("category").array
    return names.reorder_categories(sorted(names.categories, key=str))


def _counts_as_int(table: pd.DataFrame) -> pd.DataFrame:
    table[list(COUNT_METRICS)] = table[list(COUNT_METRICS)].fillna(0).astype(np.int64)
    return table


def segment_index(s_m: np.ndarray, length_m: float) -> np.ndarray:
    """j = ⌊s / L⌋ as float (NaN where s is NaN).

    Raises
    ------
    ValueError
        ``length_m`` is not a positive number.
    """
    if not length_m > 0:
        raise ValueError(f"segment length_m = {length_m!r} must be > 0")
    return np.floor(np.asarray(s_m, dtype=float) / length_m)


class SegmentAccuracy:
    """Accuracy per network edge, per (route, edge) and per route segment, collected over groups of trucks.

    Parameters
    ----------
    edges : DataFrame
        The scenario's edges table (one row per route and edge, in driving
        order) of the routes to map.
    variants : dict
        {variant: [quantity, ...]}.
    length_m : float
        Segment length L, m.

    Raises
    ------
    ValueError
        ``length_m`` is not positive.

    Examples
    --------
    >>> tables = SegmentAccuracy(edges, variants)          # doctest: +SKIP
    >>> for piece in iter_scored(run_dir, ["edge", "lane_pos_m"]):
    ...     tables.add(piece.steps, station_m(piece.steps, truth))
    >>> tables.segments                                     # doctest: +SKIP
    """

    def __init__(self, edges: pd.DataFrame, variants: dict[str, list[str]], length_m: float = SEGMENT_M) -> None:
        segment_index(np.zeros(0), length_m)  # checks length_m
        self.edges, self.variants, self.length_m = edges, variants, float(length_m)
        self._parts: dict[str, list] = {"network": [], "route": [], "segment": []}

    def add(self, steps: pd.DataFrame, s_m: np.ndarray) -> SegmentAccuracy:
        """Add the scored samples of whole trucks (``route``, ``edge``, ``truck_id``, errors) at stations ``s_m``."""
        piece = PieceErrors(steps, self.variants)  # the errors prepared once for the three groupings
        route, edge = _named(steps["route"]), _named(steps["edge"])
        self._parts["route"].append(piece.grouped_sums({"route": route, "edge_id": edge}, {"route": str,
                                                                                             "edge_id": str}))
        network = np.asarray(edge.isin(self.edges["edge_id"].unique()))
        self._parts["network"].append(piece.grouped_sums(
            {"edge_id": pd.Categorical.from_codes(np.where(network, edge.codes, -1), dtype=edge.dtype)},
            {"edge_id": str}))
        j = segment_index(s_m, self.length_m)
        self._parts["segment"].append(piece.grouped_sums({"route": route, "segment": j},
                                                         {"route": str, "segment": np.int64}))
        return self

    @property
    def route_edges(self) -> pd.DataFrame:
        """One row per (route, edge) of ``edges``, in its order: route, edge_id, :data:`EDGE_GEOMETRY`,
        n_samples, n_trucks (0 where no truck was scored) and the :func:`grouped_accuracy` metrics (NaN
        without samples)."""
        metrics = grouped_accuracy(self._parts["route"], ["route", "edge_id"], self.variants)
        table = self.edges[["route", "edge_id", *EDGE_GEOMETRY]].merge(metrics, on=["route", "edge_id"], how="left")
        return _counts_as_int(table)

    @property
    def network_edges(self) -> pd.DataFrame:
        """One row per distinct edge id of ``edges`` (first-seen order), pooled over every route and truck that
        drove it: edge_id, :data:`NETWORK_EDGE_GEOMETRY`, ``routes`` (the routes through it, ``;``-joined),
        n_samples, n_trucks and the :func:`grouped_accuracy` metrics; samples on edges that are not in
        ``edges`` (junction-internal lanes) are left out."""
        metrics = grouped_accuracy(self._parts["network"], ["edge_id"], self.variants)
        routes = self.edges.groupby("edge_id", sort=False)["route"].agg(";".join).rename("routes")
        geometry = (self.edges.drop_duplicates("edge_id")[["edge_id", *NETWORK_EDGE_GEOMETRY]]
                    .merge(routes, on="edge_id"))
        return _counts_as_int(geometry.merge(metrics, on="edge_id", how="left"))

    @property
    def segments(self) -> pd.DataFrame:
        """One row per (route, segment [j·L, (j+1)·L)) with samples, sorted: route, segment (j), s_start_m,
        s_end_m, n_samples, n_trucks and the :func:`grouped_accuracy` metrics; NaN stations are left out."""
        table = grouped_accuracy(self._parts["segment"], ["route", "segment"], self.variants)
        table.insert(2, "s_start_m", table["segment"] * self.length_m)
        table.insert(3, "s_end_m", (table["segment"] + 1) * self.length_m)
        return table


def truck_bin_means(s_m: np.ndarray, values: np.ndarray, truck_ids: np.ndarray, bin_m: float) -> pd.DataFrame:
    """Per station bin j = ⌊s / bin_m⌋ and truck: the mean of ``values`` and its sample count.

    NaN stations and NaN values are left out.

    Returns
    -------
    DataFrame
        Columns bin, truck_id, n_samples, mean; sorted by bin and truck.

    Raises
    ------
    ValueError
        ``bin_m`` is not positive.
    """
    j = segment_index(s_m, bin_m)
    values = np.asarray(values, dtype=float)
    keep = np.isfinite(j) & np.isfinite(values)
    codes, names = _sorted_codes(truck_ids)
    groups = Groups([j[keep].astype(np.int64), codes[keep]])
    means = groups.means(values[keep]).to_numpy()[:, 0]
    return pd.DataFrame({"bin": groups.index.get_level_values(0).to_numpy(dtype=np.int64),
                         "truck_id": names[groups.index.get_level_values(1).to_numpy(dtype=np.int64)],
                         "n_samples": np.bincount(groups.ids, minlength=groups.size), "mean": means})


def _sorted_codes(truck_ids) -> tuple[np.ndarray, np.ndarray]:
    """Per sample the number of its truck among the sorted truck names, and those names (str)."""
    if isinstance(getattr(truck_ids, "dtype", None), pd.CategoricalDtype):
        categorical = pd.Categorical(truck_ids)
        names = np.asarray(categorical.categories.astype(str), dtype=str)
        order = np.argsort(names, kind="stable")
        rank = np.empty(order.size, dtype=np.int64)
        rank[order] = np.arange(order.size)
        return rank[np.asarray(categorical.codes, dtype=np.int64)], names[order]
    codes, names = pd.factorize(np.asarray(truck_ids).astype(str), sort=True)
    return codes.astype(np.int64), np.asarray(names, dtype=str)


def quantiles_over_trucks(per_truck: list[pd.DataFrame], quantiles: tuple[float, ...]) -> pd.DataFrame:
    """Per bin, quantiles over trucks of each truck's mean (:func:`truck_bin_means` of disjoint sets of trucks).

    Returns
    -------
    DataFrame
        One row per bin with samples, in station order: bin, n_samples,
        n_trucks and one column ``qNN`` per quantile (``q10`` for 0.1);
        no rows when no truck has a sample.
    """
    names = [f"q{round(100 * q):02d}" for q in quantiles]
    means = pd.concat(per_truck, ignore_index=True) if per_truck else pd.DataFrame()
    if means.empty:
        return pd.DataFrame(columns=["bin", "n_samples", "n_trucks", *names]).astype(
            {"bin": np.int64, "n_samples": np.int64, "n_trucks": np.int64, **{n: float for n in names}})
    grouped = means.groupby("bin", sort=True)
    bands = grouped["mean"].quantile(list(quantiles)).unstack()
    bands.columns = names
    counts = pd.DataFrame({"n_samples": grouped["n_samples"].sum(), "n_trucks": grouped.size()})
    return pd.concat([counts, bands], axis=1).rename_axis("bin").reset_index()
