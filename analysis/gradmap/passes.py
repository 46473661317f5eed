"""Every pass of every truck over a segment, as one measurement of that segment's slope.

For each trip of a run, in time order, with a slope estimator's recorded
mean β̂_k and variance P_k:

1. **Smooth** the whole record with the RTS backward pass
   (:func:`analysis.gradmap.smoother.rts_random_walk`), q the estimator's own
   grade process noise (:func:`grade_process_noise`).
2. **Leave out the warm-up** (the run's ``[scoring] warmup_s`` after the
   trip's first sample), as the scores do.
3. **Place each sample at the truck's centre.**  The truck's front is at
   lane position p on its edge; an odometer d = o_v + p, with o_v the sum of
   the lengths of the edges visited before visit v, runs along the trip.  The
   estimate is of the slope under the truck — SUMO's slope is the chord from
   the truck's back to its front — so the sample belongs to the road at
   c = d − ℓ_truck / 2, mapped back to its visit and lane position (possibly
   on the previous edge).
4. **One pass = one visit of an edge by a trip** (a loop trip visits an edge
   once per lap).  Its measurement of segment j is the distance-weighted mean
   of the smoothed slope over its samples there,

       y_pj = Σ_k w_k β̂_{k|n} / Σ_k w_k,   w_k = d_k − d_{k−1} (m),

   kept when the pass covered at least :data:`MIN_COVERAGE` of the segment
   (Σ w_k ≥ MIN_COVERAGE · segment length).  Its spread
   s²_pj = Σ_k w_k (β̂_{k|n} − y_pj)² / Σ_k w_k is how much the smoothed slope
   varies inside the segment on that pass: the road's own variation within
   the segment (what a segment mean cannot represent) plus the estimate's
   noise there.

The bias unit of a pass is its trip: the accelerometer's offset is drawn
per trip and constant over it (:mod:`analysis.gradmap.fusion`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.gradmap.network import RoadNetwork
from analysis.gradmap.smoother import rts_random_walk
from analysis.rundir import SCENARIO_DIR, estimate_column, read_experiment, read_steps, read_trucks, truck_groups
from sumo_net.fleet import read_fleet
from sumo_net.scenario import Scenario

#: Least share of a segment a pass must cover to count as a measurement of it.
MIN_COVERAGE = 0.5
#: Grade process noise of the smoother when the estimator states none, rad²/s (the tuned slope filters').
DEFAULT_GRADE_NOISE = 1e-4
#: Odometer span reserved per trip when the visits of many trips are searched at once, m.
_TRIP_SPAN_M = 1e9
#: Columns of an observation table (:func:`run_observations`).
OBSERVATION_COLUMNS = ("run", "trip", "truck", "pass", "segment_row", "t_s", "slope_rad", "var_rad2", "spread_rad2",
                       "coverage")


@dataclass(frozen=True)
class SlopeVariant:
    """The recorded slope estimator a map is built from: its name and the process noise its smoother uses."""

    name: str
    grade_noise: float

    @property
    def columns(self) -> list[str]:
        """Its recorded mean and variance columns."""
        return [estimate_column(self.name, "slope_rad"), estimate_column(self.name, "slope_var_rad2")]


def grade_process_noise(spec: dict, step_s: float) -> float:
    """q of a recorded variant (its ``experiment.json`` entry), rad²/s.

    The second entry of its ``process_noise`` — per second with
    ``process_noise_basis = "second"``, per step otherwise (then divided by the
    step) — as given, else its kind's default; :data:`DEFAULT_GRADE_NOISE` for
    a kind without one (or that does not load here).
    """
    from estimators.registry import resolve

    params = dict(spec.get("params") or {})
    with contextlib.suppress(ValueError):  # a kind that does not load here: its given params only
        params = {**resolve(spec["kind"]).hyperparameters(), **params}
    noise = params.get("process_noise")
    if noise is None:
        return DEFAULT_GRADE_NOISE
    q = float(list(noise)[1])
    return q if params.get("process_noise_basis", "step") == "second" else q / step_s


def _padded(codes: np.ndarray, rank: np.ndarray, values: np.ndarray, n_tracks: int) -> np.ndarray:
    table = np.full((int(rank.max()) + 1, n_tracks), np.nan)
    table[rank, codes] = values
    return table


def smoothed_slope(steps: pd.DataFrame, variant: SlopeVariant) -> tuple[np.ndarray, np.ndarray]:
    """β̂_{k|n} and P_{k|n} of every row of ``steps`` (rows of each trip in time order), smoothed per trip."""
    codes = steps["truck_id"].cat.codes.to_numpy()
    rank = steps.groupby("truck_id", observed=True).cumcount().to_numpy()
    n = int(codes.max()) + 1
    mean_col, var_col = variant.columns
    t = _padded(codes, rank, steps["t_s"].to_numpy(), n)
    dt = np.vstack([np.diff(t, axis=0), np.full((1, n), np.nan)])
    mean, var = rts_random_walk(_padded(codes, rank, steps[mean_col].to_numpy(), n),
                                _padded(codes, rank, steps[var_col].to_numpy(), n), dt, variant.grade_noise)
    return mean[rank, codes], var[rank, codes]


def centre_positions(steps: pd.DataFrame, half_length_m: np.ndarray,
                     edge_length: pd.Series) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Edge, lane position and visit number of each row's truck centre, and the odometer step w_k (m).

    Rows of each trip in time order (module docstring, step 3).  A visit starts
    where the trip, the edge or (by more than 1 m backwards) the lane position
    changes; its length is the edge's, or the largest position seen on it for
    an edge the network lacks.  A centre before the trip's first edge has
    edge None and visit −1.
    """
    trip = steps["truck_id"].cat.codes.to_numpy().astype(np.int64)
    edge = steps["edge"].astype(str).to_numpy()
    pos = steps["lane_pos_m"].to_numpy(dtype=float)
    new_trip = np.r_[True, trip[1:] != trip[:-1]]
    new_visit = new_trip | np.r_[True, edge[1:] != edge[:-1]] | np.r_[False, pos[1:] < pos[:-1] - 1.0]
    visit = np.cumsum(new_visit) - 1
    starts = np.flatnonzero(new_visit)
    length = edge_length.reindex(edge[starts]).to_numpy(dtype=float)
    length = np.where(np.isfinite(length), length, pd.Series(pos).groupby(visit).max().to_numpy())
    ends = np.cumsum(length)
    visit_trip = trip[starts]
    first_of_trip = np.r_[True, visit_trip[1:] != visit_trip[:-1]]
    global_start = ends - length
    offset = global_start - global_start[first_of_trip][np.cumsum(first_of_trip) - 1]   # within the trip
    odometer = offset[visit] + pos
    step = np.where(new_trip, 0.0, np.r_[0.0, np.diff(odometer)])
    span = _TRIP_SPAN_M * visit_trip
    index = np.searchsorted(span + offset, _TRIP_SPAN_M * trip + odometer - half_length_m, side="right") - 1
    inside = (index >= 0) & (visit_trip[np.clip(index, 0, None)] == trip)
    centre_visit = np.where(inside, index, -1)
    centre_pos = odometer - half_length_m - offset[np.clip(centre_visit, 0, None)]
    centre_edge = np.where(inside, edge[starts][np.clip(centre_visit, 0, None)], None)
    return centre_edge, centre_pos, centre_visit, np.maximum(step, 0.0)


def group_observations(steps: pd.DataFrame, network: RoadNetwork, variant: SlopeVariant, warmup_s: float,
                       half_length_m: np.ndarray) -> pd.DataFrame:
    """The per-(pass, segment) measurements of the trips in ``steps`` (module docstring).

    ``half_length_m`` holds half the length of each trip's truck, by the trip's
    code in the ``truck_id`` categorical.  Columns: trip (its id), pass (its
    visit number within ``steps``), segment_row, t_s (distance-weighted mean
    time), slope_rad (y_pj), var_rad2 (the smoothed variance's mean), spread_rad2 (s²_pj), coverage.
    """
    steps = steps.sort_values(["truck_id", "t_s"], kind="stable").reset_index(drop=True)
    mean, var = smoothed_slope(steps, variant)
    edge, pos, visit, step = centre_positions(steps, half_length_m[steps["truck_id"].cat.codes.to_numpy()],
                                              network.edges["length_m"])
    t = steps["t_s"].to_numpy()
    start = steps.groupby("truck_id", observed=True)["t_s"].transform("min").to_numpy()
    rows = network.segment_index(edge, pos)
    keep = (rows >= 0) & (t - start >= warmup_s) & np.isfinite(mean) & np.isfinite(var) & (step > 0)
    w = step[keep]
    frame = pd.DataFrame({"pass": visit[keep], "segment_row": rows[keep], "w": w, "wt": w * t[keep],
                          "wy": w * mean[keep], "wyy": w * mean[keep] ** 2, "wv": w * var[keep],
                          "trip": steps["truck_id"].astype(str).to_numpy()[keep]})
    sums = frame.groupby(["pass", "segment_row"], sort=True).agg(
        w=("w", "sum"), wt=("wt", "sum"), wy=("wy", "sum"), wyy=("wyy", "sum"), wv=("wv", "sum"),
        trip=("trip", "first")).reset_index()
    coverage = sums["w"].to_numpy() / network.segments["length_m"].to_numpy()[sums["segment_row"].to_numpy()]
    return pd.DataFrame({"trip": sums["trip"].to_numpy(), "pass": sums["pass"].to_numpy(),
                         "segment_row": sums["segment_row"].to_numpy(), "t_s": (sums["wt"] / sums["w"]).to_numpy(),
                         "slope_rad": (sums["wy"] / sums["w"]).to_numpy(),
                         "var_rad2": (sums["wv"] / sums["w"]).to_numpy(),
                         "spread_rad2": np.maximum(sums["wyy"] / sums["w"] - (sums["wy"] / sums["w"]) ** 2, 0.0),
                         "coverage": coverage})[coverage >= MIN_COVERAGE].reset_index(drop=True)


def run_observations(run_dir: Path, network: RoadNetwork, variant: SlopeVariant) -> pd.DataFrame:
    """Every pass measurement of one run (:data:`OBSERVATION_COLUMNS`; ``trip``, ``truck`` and ``pass`` are
    unique over runs: ``<run id>/<trip id>``, ``<run id>/<truck id>``, ``<run id>/<trip id>/<visit>``)."""
    meta = read_experiment(run_dir)
    run_id = str(meta.get("run_id", Path(run_dir).name))
    trucks = read_trucks(run_dir).set_index("vehicle_id")
    fleet = read_fleet(Scenario.from_dir(Path(run_dir) / SCENARIO_DIR).route_file)
    parts = []
    for group in truck_groups(run_dir):
        steps = read_steps(run_dir, ["t_s", "truck_id", "edge", "lane_pos_m", *variant.columns], group)
        steps["truck_id"] = steps["truck_id"].cat.remove_unused_categories()
        names = steps["truck_id"].cat.categories.astype(str)
        half = np.array([fleet[name].truck.length_m / 2.0 for name in names])
        part = group_observations(steps, network, variant, float(meta["scoring"]["warmup_s"]), half)
        part["pass"] = part["trip"] + "/" + part["pass"].astype(str)
        parts.append(part)
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=list(OBSERVATION_COLUMNS))
    table["truck"] = run_id + "/" + table["trip"].map(trucks["truck_id"]).astype(str)
    table["trip"] = run_id + "/" + table["trip"]
    table["pass"] = run_id + "/" + table["pass"]
    table["run"] = run_id
    return table[list(OBSERVATION_COLUMNS)]
