"""Per-edge and per-truck sufficient statistics (n, Σe, Σe²) of one slope variant over a whole run, by one
engine, timed, with the process's peak RSS (docs/findings/analysis_scale.md).

Usage: python docs/findings/analysis_engines.py RUN_DIR numpy|acero|duckdb   (THREADS=k for DuckDB, default 1)
"""
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds

run, engine = Path(sys.argv[1]), sys.argv[2]
V, T = "imm_ckf_tuned.slope_rad", "true.slope_rad"
files = [str(p) for p in sorted((run / "steps").glob("part-*.parquet"))]
t0 = time.perf_counter()
if engine == "numpy":  # what the analysis does: pruned pyarrow reads per truck group, numpy bincount
    from analysis.metrics.group_means import group_ids
    from analysis.rundir import StepChunks
    chunks = StepChunks(run)
    for group in chunks.groups():
        t = chunks.read(["truck_id", "edge", V, T], group)
        e = (t[V].to_numpy() - t[T].to_numpy()) * 180 / np.pi
        ok = np.isfinite(e)
        for key in ("edge", "truck_id"):
            ids, index = group_ids([t[key][ok]])
            sums = [np.bincount(ids, w, len(index)) for w in (None, e[ok], e[ok] ** 2)]
elif engine == "duckdb":
    import duckdb
    con = duckdb.connect()
    con.execute(f"SET threads={os.environ.get('THREADS', '1')}")
    scored = (f'WITH s AS (SELECT truck_id, edge, ("{V}" - "{T}") * 180 / pi() AS e FROM read_parquet({files!r}) '
              f'WHERE isfinite("{V}" - "{T}"))')
    for key in ("edge", "truck_id"):
        con.execute(f"{scored} SELECT {key}, count(*), sum(e), sum(e * e) FROM s GROUP BY {key}").fetchall()
elif engine == "acero":  # pyarrow.dataset scan into one table, Table.group_by
    t = ds.dataset(files, format="parquet").to_table(columns=["truck_id", "edge", V, T])
    e = pc.multiply(pc.subtract(t[V], t[T]), 180 / np.pi)
    t = pa.table({"truck_id": t["truck_id"].cast(pa.string()), "edge": t["edge"].cast(pa.string()), "e": e,
                  "e2": pc.multiply(e, e)}).filter(pc.is_finite(e))
    for key in ("edge", "truck_id"):
        t.group_by(key).aggregate([("e", "count"), ("e", "sum"), ("e2", "sum")])
print(engine, "s", round(time.perf_counter() - t0, 2),
      "peak_rss_mb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024)
