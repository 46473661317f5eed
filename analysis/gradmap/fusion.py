"""Fuse every pass's slope measurements into one slope per segment, with per-trip biases estimated jointly.

Model of the measurement y_i of pass i over segment s(i), made on trip t(i)
(:mod:`analysis.gradmap.passes`), all in rad:

.. math::

    y_i = m_{s(i)} + b_{t(i)} + e_i, \\qquad e_i \\sim N(0, \\sigma_e^2), \\qquad b_t \\sim N(0, \\sigma_b^2),

m_s the segment's slope, b_t the trip's bias (an accelerometer offset β_b = b/g
and mounting pitch are constant over a trip, so they shift every pass of it
alike).  The prior **mean zero over the fleet** is what keeps the map's
absolute level identifiable: without it m + c, b − c fit equally well.

**Elevation closure.**  Where a road closes on itself (a loop, or two ways
between the same nodes) the slopes must integrate to the same height.  Each
node n gets an elevation z_n and each edge e whose every segment has a
measurement one equation

.. math::

    z_{to(e)} - z_{from(e)} = \\sum_{s \\in e} \\ell_s\\, m_s \\; \\pm \\; \\sigma_c

(ℓ_s the segment length along the lane; sin m ≈ m, an error below 0.2 % at an
8 % grade), with a weak prior z_n ~ N(0, (1 km)²) that only fixes their datum.
On a loop this determines the trips' mean bias from the data: a
common offset c of the slopes would lift the loop's end c·ℓ_loop above its
start.

All unknowns u = (m, b, z) are the least-squares solution of the normal
equations N u = r, assembled densely and solved by Cholesky; the map's
uncertainty is the posterior covariance N⁻¹ (its m block's diagonal), which
includes the uncertainty of the bias corrections and of the fleet's common
level.  The variances σ_e², σ_b² are estimated from the data by
alternating with the solve (``iterations`` times): σ_e² = Σ r_i² / (n_obs −
n_m − n_b) from the residuals r_i, and σ_b² = mean_t (b̂_t² + Var b̂_t) (the EM
step of the bias variance).  The dense solve costs O(n³) in the number of
unknowns: well under a second for a few thousand segments and trips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg

from analysis.gradmap.network import RoadNetwork


@dataclass(frozen=True)
class FusionSettings:
    """Settings of :func:`fuse`.

    Attributes
    ----------
    noise_std_deg, bias_std_deg : float
        Starting values of σ_e and σ_b, deg (kept as they are when ``iterations`` is 0).
    closure_std_m : float
        σ_c of an edge's elevation closure, m.
    node_prior_std_m : float
        σ of the node elevations' datum prior, m.
    iterations : int
        Re-estimations of σ_e and σ_b (module docstring).
    """

    noise_std_deg: float = 0.3
    bias_std_deg: float = 0.5
    closure_std_m: float = 0.5
    node_prior_std_m: float = 1000.0
    iterations: int = 5

    def __post_init__(self) -> None:
        for name in ("noise_std_deg", "bias_std_deg", "closure_std_m", "node_prior_std_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FusionSettings.{name} = {getattr(self, name)!r} must be > 0")
        if self.iterations < 0:
            raise ValueError(f"FusionSettings.iterations = {self.iterations!r} must be >= 0")


@dataclass(frozen=True)
class FusedMap:
    """What :func:`fuse` estimated.

    Attributes
    ----------
    segments : DataFrame
        One row per segment with a measurement: segment_row (row of
        :attr:`RoadNetwork.segments`), slope_rad, slope_std_rad, passes, trucks,
        spread_rad (the root mean over its passes of their within-segment
        spread s²_pj, :mod:`analysis.gradmap.passes`; 0 without that column).
    biases : DataFrame
        One row per trip: trip, bias_rad, bias_std_rad, passes.
    noise_std_rad, bias_std_rad : float
        The final σ_e and σ_b.
    """

    segments: pd.DataFrame
    biases: pd.DataFrame
    noise_std_rad: float
    bias_std_rad: float


class _Unknowns:
    """Index of the unknowns (m, b, z) of one fusion."""

    def __init__(self, observations: pd.DataFrame, network: RoadNetwork):
        self.segment_rows, self.seg = np.unique(observations["segment_row"].to_numpy(), return_inverse=True)
        self.trips, self.trip = np.unique(observations["trip"].to_numpy().astype(str), return_inverse=True)
        segs = network.segments.iloc[self.segment_rows]
        counts = network.segments.groupby("edge", sort=False).size()
        seen = segs.groupby("edge", sort=False).size()
        closed = seen.index[seen.to_numpy() == counts.reindex(seen.index).to_numpy()]
        self.closed_edges = network.edges.loc[closed]
        ends = np.concatenate([self.closed_edges["from_node"], self.closed_edges["to_node"]])
        self.nodes = np.unique(ends.astype(str))
        self.n_m, self.n_b, self.n_z = len(self.segment_rows), len(self.trips), len(self.nodes)
        self.size = self.n_m + self.n_b + self.n_z


def _normal_equations(index: _Unknowns, y: np.ndarray, network: RoadNetwork, settings: FusionSettings,
                      noise_var: float, bias_var: float) -> tuple[np.ndarray, np.ndarray]:
    """N and r of the module docstring's least-squares problem."""
    n_m, n_b = index.n_m, index.n_b
    N = np.zeros((index.size, index.size))
    r = np.zeros(index.size)
    w = 1.0 / noise_var
    m_count = np.bincount(index.seg, minlength=n_m)
    b_count = np.bincount(index.trip, minlength=n_b)
    N[np.arange(n_m), np.arange(n_m)] = w * m_count
    N[np.arange(n_m, n_m + n_b), np.arange(n_m, n_m + n_b)] = w * b_count + 1.0 / bias_var
    pairs = w * np.bincount(index.seg * n_b + index.trip, minlength=n_m * n_b).reshape(n_m, n_b)
    N[:n_m, n_m:n_m + n_b] = pairs
    N[n_m:n_m + n_b, :n_m] = pairs.T
    r[:n_m] = w * np.bincount(index.seg, weights=y, minlength=n_m)
    r[n_m:n_m + n_b] = w * np.bincount(index.trip, weights=y, minlength=n_b)
    node_of = {n: n_m + n_b + k for k, n in enumerate(index.nodes)}
    segment_of = {row: k for k, row in enumerate(index.segment_rows)}
    rows_of_edge = network.segments.groupby("edge", sort=False).indices
    lengths = network.segments["length_m"].to_numpy()
    closed = index.closed_edges
    for edge, start, end in zip(closed["edge"], closed["from_node"], closed["to_node"]):
        rows = rows_of_edge[edge]
        unknowns = np.array([*(segment_of[row] for row in rows), node_of[str(end)], node_of[str(start)]])
        a = np.concatenate([-lengths[rows], [1.0, -1.0]])
        if start == end:  # a loop edge: its nodes' terms cancel
            unknowns, a = unknowns[:-2], a[:-2]
        N[np.ix_(unknowns, unknowns)] += np.outer(a, a) / settings.closure_std_m**2
    z = np.arange(n_m + n_b, index.size)
    N[z, z] += 1.0 / settings.node_prior_std_m**2
    return N, r


def _solve(N: np.ndarray, r: np.ndarray, wanted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """u = N⁻¹ r and the diagonal of N⁻¹ at the indices ``wanted``."""
    factor = scipy.linalg.cho_factor(N, lower=True)
    columns = scipy.linalg.cho_solve(factor, np.eye(len(r))[:, wanted])
    return scipy.linalg.cho_solve(factor, r), columns[wanted, np.arange(len(wanted))]


def fuse(observations: pd.DataFrame, network: RoadNetwork, settings: FusionSettings = FusionSettings()) -> FusedMap:
    """The joint least-squares map, trip biases and node elevations of ``observations`` (module docstring).

    Parameters
    ----------
    observations : DataFrame
        Pass measurements with trip, truck, pass, segment_row and slope_rad
        (:data:`analysis.gradmap.passes.OBSERVATION_COLUMNS`).
    network : RoadNetwork
    settings : FusionSettings

    Raises
    ------
    ValueError
        No observations.
    """
    if not len(observations):
        raise ValueError("no pass measurements to fuse (no trip covered a segment after its warm-up)")
    index = _Unknowns(observations, network)
    y = observations["slope_rad"].to_numpy(dtype=float)
    noise_var, bias_var = np.radians(settings.noise_std_deg) ** 2, np.radians(settings.bias_std_deg) ** 2
    b = slice(index.n_m, index.n_m + index.n_b)
    for _ in range(settings.iterations):
        u, bias_cov = _solve(*_normal_equations(index, y, network, settings, noise_var, bias_var),
                             np.arange(index.n_m, index.n_m + index.n_b))
        residual = y - u[index.seg] - u[index.n_m + index.trip]
        noise_var = max(float(residual @ residual) / max(len(y) - index.n_m - index.n_b, 1), 1e-12)
        bias_var = max(float(np.mean(u[b] ** 2 + bias_cov)), 1e-12)
    u, cov = _solve(*_normal_equations(index, y, network, settings, noise_var, bias_var), np.arange(index.size))
    std = np.sqrt(cov)
    grouped = observations.groupby(index.seg)
    segments = pd.DataFrame({"segment_row": index.segment_rows, "slope_rad": u[:index.n_m],
                             "slope_std_rad": std[:index.n_m], "passes": grouped["pass"].nunique().to_numpy(),
                             "trucks": grouped["truck"].nunique().to_numpy(),
                             "spread_rad": np.sqrt(grouped["spread_rad2"].mean().to_numpy()
                                                   if "spread_rad2" in observations else np.zeros(index.n_m))})
    biases = pd.DataFrame({"trip": index.trips, "bias_rad": u[b], "bias_std_rad": std[b],
                           "passes": observations.groupby(index.trip)["pass"].nunique().to_numpy()})
    return FusedMap(segments, biases, float(np.sqrt(noise_var)), float(np.sqrt(bias_var)))
