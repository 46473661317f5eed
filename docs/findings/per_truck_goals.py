"""Per-truck statistics of one or more runs in the terms of the estimator goals (docs/findings/joint_filter.md):
slope RMSE median / P95 / mean over trucks (deg); mass RMSE mean / median over trucks (%) and the share of trucks
(trips) whose final mass error is within 5 %; with ``--after-first``, only the trips after each truck's first; with
``--after-empty``, only the trips after the truck's first empty trip (load 0).

Usage: python docs/findings/per_truck_goals.py RUN_DIR [RUN_DIR ...] [--after-first | --after-empty]
"""
import sys

import pandas as pd

runs = [a for a in sys.argv[1:] if not a.startswith("--")]
s = pd.concat([pd.read_parquet(f"{run}/summary.parquet") for run in runs])
if "--after-first" in sys.argv:
    s = s[s["trip"] > 0]
if "--after-empty" in sys.argv:
    truck = s["truck_id"].astype(str).str.split(".").str[0]
    first_empty = s[s["load_kg"] == 0].assign(truck=truck).groupby("truck")["trip"].min()
    s = s[s["trip"] > truck.map(first_empty).fillna(float("inf"))]
for (name, quantity), d in s.groupby(["estimator", "quantity"]):
    if quantity == "slope":
        print(f"{name:28s} slope  median {d.rmse.median():.3f}  P95 {d.rmse.quantile(0.95):.3f}  "
              f"mean {d.rmse.mean():.3f} deg   ({len(d)} truck trips)")
    else:
        within = (d.final_error.abs() / d.mass_true_kg < 0.05).mean()
        print(f"{name:28s} mass   mean {d.rmse_pct.mean():.2f} %  median {d.rmse_pct.median():.2f} %  "
              f"within 5 % at the end {100 * within:.0f} %   ({len(d)} truck trips)")
