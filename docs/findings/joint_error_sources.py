"""What is left in a mass estimator's error once the CAN torque gain is accounted for (docs/findings/joint_filter.md).

Per truck trip: the torque gain g = median of sensor / true engine torque (true torque > 200 N·m, not shifting),
and the estimator's final mass m̂. Prints the correlation of m̂/m − 1 with g − 1, and the RMS over trips of
m̂/m − 1 and of m̂/(g·m) − 1 (the error with the gain taken out).

Usage: python docs/findings/joint_error_sources.py RUN_DIR ESTIMATOR [ESTIMATOR ...]
"""
import sys

import numpy as np

from analysis.rundir import read_steps

run, names = sys.argv[1], sys.argv[2:]
cols = ["truck_id", "true.engine_torque_Nm", "sensor.engine_torque_Nm", "true.shifting", "true.mass_kg"]
s = read_steps(run, cols + [f"{n}.mass_kg" for n in names])
ok = (s["true.engine_torque_Nm"] > 200.0) & ~s["true.shifting"]
ratio = (s["sensor.engine_torque_Nm"] / s["true.engine_torque_Nm"]).where(ok)
gain = ratio.groupby(s["truck_id"], observed=True).median()
last = s.groupby("truck_id", observed=True).last()
for n in names:
    rel = last[f"{n}.mass_kg"] / last["true.mass_kg"] - 1.0
    both = np.isfinite(rel) & np.isfinite(gain)
    corrected = (1.0 + rel[both]) / gain[both] - 1.0
    print(f"{n:24s} final error RMS {100 * np.sqrt(np.mean(rel[both] ** 2)):.2f} %, corr with g − 1 "
          f"{np.corrcoef(rel[both], gain[both] - 1.0)[0, 1]:.2f}, with the gain taken out "
          f"{100 * np.sqrt(np.mean(corrected ** 2)):.2f} % ({both.sum()} trips; gain RMS "
          f"{100 * np.sqrt(np.mean((gain[both] - 1.0) ** 2)):.2f} %)")
