"""Mean per-truck RMSE per route of a run and its with-map replay (docs/findings/grade_map.md).

    python docs/findings/grade_map/per_route.py runs/aided_standard      # reads RUN and RUN/with_map
"""

import sys

import pandas as pd

from analysis.rundir import load_summary

run = sys.argv[1]
summary = pd.concat([load_summary(run), load_summary(f"{run}/with_map")])
summary["value"] = summary["rmse"].where(summary["quantity"] == "slope", summary["rmse_pct"])  # deg or %
table = summary.pivot_table(index="estimator", columns="route", values="value", aggfunc="mean")
table["all"] = summary.groupby("estimator")["value"].mean()
print(table.round(3).to_string())
