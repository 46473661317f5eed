"""The grade map read at each recorded truck position against SUMO's slope under the truck, per route.

    python docs/findings/grade_map/pointwise.py runs/aided_standard runs/grade_map/gradmap/grade_map.parquet [--truth]

With ``--truth`` the map's slopes are replaced by its designed-truth column (a perfect map of segment
means).  Prints the RMS error in deg per route, the map read piecewise constant and as the lookup reads it
(linear between segment centres, runner/sim/grade_lookup.py).
"""

import sys

import numpy as np
import pandas as pd

from analysis.gradmap import read_grade_map
from analysis.rundir import SCENARIO_DIR, read_steps, read_trucks
from runner.sim.grade_lookup import GradeMapLookup
from sumo_net.fleet import read_fleet
from sumo_net.scenario import Scenario

run, map_file = sys.argv[1], sys.argv[2]
table = read_grade_map(map_file)
if "--truth" in sys.argv:
    table = table.assign(slope_deg=table["truth_slope_deg"]).dropna(subset=["slope_deg"])
steps = read_steps(run, ["t_s", "truck_id", "true.slope_rad", "edge", "lane_pos_m"])
fleet = read_fleet(Scenario.from_dir(f"{run}/{SCENARIO_DIR}").route_file)
half = steps["truck_id"].astype(str).map({v: e.truck.length_m / 2 for v, e in fleet.items()}).to_numpy()
edges = pd.Categorical(steps["edge"].astype(str))
linear, _ = GradeMapLookup(table, map_file).rows_slopes(edges.codes, list(edges.categories),
                                                         steps["lane_pos_m"].to_numpy(), half)
constant = np.full(len(steps), np.nan)
for edge, rows in table.groupby("edge"):
    here = np.flatnonzero(edges == edge)
    centre = np.maximum(steps["lane_pos_m"].to_numpy()[here] - half[here], rows["segment_start_m"].iloc[0])
    j = np.clip(np.searchsorted(rows["segment_start_m"], centre, side="right") - 1, 0, len(rows) - 1)
    inside = centre <= rows["segment_end_m"].to_numpy()[j]
    constant[here] = np.where(inside, np.radians(rows["slope_deg"].to_numpy()[j]), np.nan)
route = steps["truck_id"].astype(str).map(read_trucks(run).set_index("vehicle_id")["route"]).to_numpy()
truth = steps["true.slope_rad"].to_numpy()
for name, value in (("constant", constant), ("linear", linear)):
    error = pd.Series(np.degrees(value - truth))
    print(name, error.groupby(route).apply(lambda e: float(np.sqrt(np.nanmean(e**2)))).round(3).to_dict())
