"""Accuracy per road segment: per network edge, per (route, edge) and per fixed-length piece of a route.

Every scored sample (:mod:`analysis.samples`) is placed on its truck's route:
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
    p95_G  = the 95th percentile of |e_k| over G (linear interpolation),

and n_samples, n_trucks (:func:`analysis.samples.accuracy_table`).  Because
every mapped sample falls in exactly one segment of its route,
Σ_j n_j · RMSE_j² = n · RMSE² of the route's pooled samples.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.samples import accuracy_table, error_column, metric_column

#: Error metrics per group; ``p95`` is the 95th percentile of the absolute error.
ERROR_METRICS = ("rmse", "bias", "p95")
#: Count columns per group (the same for every estimator).
COUNT_METRICS = ("n_samples", "n_trucks")
#: Quantile of |e| behind the ``p95`` metric.
P95_QUANTILE = 0.95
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
    keys = pd.DataFrame({"route": steps["route"].astype(str).to_numpy(), "edge": steps["edge"].astype(str).to_numpy()})
    for key, rows in keys.groupby(["route", "edge"], sort=False).indices.items():
        if key in tables:
            table = tables[key]
            s[rows] = np.interp(lane_pos[rows], table["edge_pos_m"].to_numpy(), table["s_m"].to_numpy())
    return s


def grouped_accuracy(steps: pd.DataFrame, by: list[str], variants: dict[str, list[str]]) -> pd.DataFrame:
    """:func:`analysis.samples.accuracy_table` plus the ``p95`` :func:`metric_column` of every (variant, quantity).

    Returns
    -------
    DataFrame
        One row per group (sorted by ``by``): the ``by`` columns,
        n_samples, n_trucks and per (variant, quantity) rmse, bias, p95.
    """
    table = accuracy_table(steps, by, variants)
    pairs = [(v, q) for v, qs in variants.items() for q in qs]
    absolute = pd.DataFrame({metric_column(v, q, "p95"): np.abs(steps[error_column(v, q)].to_numpy()) for v, q in pairs},
                            index=steps.index).join(steps[list(by)])
    p95 = absolute.groupby(list(by), observed=True, sort=True).quantile(P95_QUANTILE).reset_index()
    table = table.merge(p95, on=list(by), how="left")
    ordered = [metric_column(v, q, m) for v, q in pairs for m in ERROR_METRICS]
    return table[[c for c in table.columns if c not in ordered] + ordered]


def _with_edge_id(steps: pd.DataFrame) -> pd.DataFrame:
    return steps.assign(edge_id=steps["edge"].astype(str), route=steps["route"].astype(str))


def _counts_as_int(table: pd.DataFrame) -> pd.DataFrame:
    table[list(COUNT_METRICS)] = table[list(COUNT_METRICS)].fillna(0).astype(np.int64)
    return table


def route_edge_accuracy(steps: pd.DataFrame, edges: pd.DataFrame, variants: dict[str, list[str]]) -> pd.DataFrame:
    """Accuracy per (route, edge) of the routes in ``edges``.

    Parameters
    ----------
    steps : DataFrame
        Scored samples with ``route``, ``edge``, ``truck_id`` and error
        columns (:func:`analysis.samples.add_errors`).
    edges : DataFrame
        The scenario's edges table (one row per route and edge, in driving order).
    variants : dict
        {variant: [quantity, ...]}.

    Returns
    -------
    DataFrame
        One row per (route, edge) of ``edges``, in its order: route,
        edge_id, :data:`EDGE_GEOMETRY`, n_samples, n_trucks (0 where no
        truck was scored) and the :func:`grouped_accuracy` metrics (NaN
        without samples).
    """
    metrics = grouped_accuracy(_with_edge_id(steps), ["route", "edge_id"], variants)
    table = edges[["route", "edge_id", *EDGE_GEOMETRY]].merge(metrics, on=["route", "edge_id"], how="left")
    return _counts_as_int(table)


def network_edge_accuracy(steps: pd.DataFrame, edges: pd.DataFrame, variants: dict[str, list[str]]) -> pd.DataFrame:
    """Accuracy per network edge, pooled over every route and truck that drove it.

    Parameters
    ----------
    steps, variants
        As in :func:`route_edge_accuracy`; samples on edges that are not
        in ``edges`` (junction-internal lanes) are left out.
    edges : DataFrame
        The scenario's edges table; an edge listed for several routes is one row.

    Returns
    -------
    DataFrame
        One row per distinct edge id of ``edges`` (first-seen order):
        edge_id, :data:`NETWORK_EDGE_GEOMETRY`, ``routes`` (the routes
        through it, ``;``-joined), n_samples, n_trucks and the
        :func:`grouped_accuracy` metrics.
    """
    on_edges = _with_edge_id(steps)
    on_edges = on_edges[on_edges["edge_id"].isin(edges["edge_id"])]
    metrics = grouped_accuracy(on_edges, ["edge_id"], variants)
    routes = edges.groupby("edge_id", sort=False)["route"].agg(";".join).rename("routes")
    geometry = edges.drop_duplicates("edge_id")[["edge_id", *NETWORK_EDGE_GEOMETRY]].merge(routes, on="edge_id")
    return _counts_as_int(geometry.merge(metrics, on="edge_id", how="left"))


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


def segment_accuracy(steps: pd.DataFrame, s_m: np.ndarray, variants: dict[str, list[str]],
                     length_m: float = SEGMENT_M) -> pd.DataFrame:
    """Accuracy per route segment [j·L, (j+1)·L), over every truck that drove it.

    Parameters
    ----------
    steps : DataFrame
        Scored samples with ``route``, ``truck_id`` and error columns.
    s_m : ndarray
        Station of every sample (:func:`station_m`); NaN samples are left out.
    variants : dict
        {variant: [quantity, ...]}.
    length_m : float
        Segment length L, m.

    Returns
    -------
    DataFrame
        One row per (route, segment) with samples, sorted: route, segment
        (j), s_start_m, s_end_m, n_samples, n_trucks and the
        :func:`grouped_accuracy` metrics.
    """
    j = segment_index(s_m, length_m)
    mapped = np.isfinite(j)
    frame = steps[mapped].assign(route=steps["route"].astype(str)[mapped], segment=j[mapped].astype(np.int64))
    table = grouped_accuracy(frame, ["route", "segment"], variants)
    table.insert(2, "s_start_m", table["segment"] * length_m)
    table.insert(3, "s_end_m", (table["segment"] + 1) * length_m)
    return table
