"""Per slope filter of a run: the regression of its slope error on v_y r_z / g in turns, and the IMM's mode
probabilities on straights and in turns (docs/findings/truth_fidelity.md).

Usage: python docs/findings/turning_terms.py RUN_DIR
"""
import sys
import numpy as np
from analysis.rundir import read_steps, read_experiment
run = sys.argv[1]
meta = read_experiment(run)
names = [e["name"] for e in meta["estimators"]]
cols = ["t_s", "truck_id", "true.slope_rad", "true.lateral_velocity_mps", "true.yaw_rate_radps", "true.speed_mps"]
slope = [n for n in names if any(k in n for k in ("ckf", "ekf", "imm"))]
cols += [f"{n}.slope_rad" for n in slope] + [f"{n}.p_kinematic" for n in names if n.startswith("imm")]
s = read_steps(run, cols)
start = s.groupby("truck_id", observed=True)["t_s"].transform("min")
s = s[(s["t_s"] - start) >= meta["scoring"]["warmup_s"]]
term = s["true.lateral_velocity_mps"] * s["true.yaw_rate_radps"] / 9.80665
v = s["true.speed_mps"].clip(lower=1.0)
radius = v / s["true.yaw_rate_radps"].abs().clip(lower=1e-9)
turning = radius <= 250.0
straight = radius > 1000.0
print(f"turning samples {turning.sum()}, straight {straight.sum()}")
for n in slope:
    err = (s[f"{n}.slope_rad"] - s["true.slope_rad"])[turning]
    x = term[turning]
    ok = np.isfinite(err) & np.isfinite(x)
    b = np.polyfit(x[ok], err[ok], 1)[0]
    print(f"{n:28s} regression of slope error on v_y r_z / g in turns: {b:+.2f}")
for n in names:
    if n.startswith("imm"):
        p = s[f"{n}.p_kinematic"]
        print(f"{n:28s} mean p_kinematic straight {p[straight].mean():.3f} turning {p[turning].mean():.3f}")
