"""The ``grade_map.parquet`` file: its columns, writing it and reading one back with every check.

=====================  =====================================================
edge                   SUMO edge id
segment_start_m        start of the segment, lane position on the edge, m
segment_end_m          end of the segment, m (segments of an edge are contiguous)
slope_deg              fused slope, deg (positive uphill)
slope_std_deg          its stated standard deviation, deg
passes                 passes fused into it
trucks                 distinct trucks among them
truth_slope_deg        the designed slope's mean over the segment, deg (NaN
                       where the network has no designed truth)
slope_spread_deg       optional: how much the slope varies inside the
                       segment (the passes' root-mean within-segment spread,
                       :mod:`analysis.gradmap.passes`), deg; a reader of the
                       map at a point adds it to the std (0 when absent)
=====================  =====================================================
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from sumo_net.files import write_parquet

#: Columns of a grade map, in order.
GRADE_MAP_COLUMNS = ("edge", "segment_start_m", "segment_end_m", "slope_deg", "slope_std_deg", "passes", "trucks",
                     "truth_slope_deg")
#: The optional column after them.
SPREAD_COLUMN = "slope_spread_deg"


def write_grade_map(table: pd.DataFrame, path: Path) -> Path:
    """Write a grade map table (:data:`GRADE_MAP_COLUMNS`, and :data:`SPREAD_COLUMN` if it has one) as parquet."""
    columns = [*GRADE_MAP_COLUMNS, *([SPREAD_COLUMN] if SPREAD_COLUMN in table else [])]
    return write_parquet(Path(path), pa.Table.from_pandas(table[columns], preserve_index=False))


def read_grade_map(path: str | Path) -> pd.DataFrame:
    """A grade map file, checked: the columns, finite slopes, positive stds, ordered segments.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not a parquet file, a missing column (listing the file's), or a bad
        value (naming the column, the edge and the value).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"grade map not found: {path}")
    try:
        table = pd.read_parquet(path)
    except (OSError, pa.ArrowException) as err:
        raise ValueError(f"{path}: not a parquet grade map ({err})") from None
    missing = [c for c in GRADE_MAP_COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"{path}: grade map column(s) {', '.join(missing)} missing; the file has: "
                         f"{', '.join(map(str, table.columns))}")
    table = table.astype({"edge": str})
    if SPREAD_COLUMN not in table:
        table[SPREAD_COLUMN] = 0.0
    slope_ok = np.isfinite(table["slope_deg"]) & (table["slope_deg"].abs() < 45)
    checks = (("slope_deg", slope_ok, "a slope in (−45, 45) deg"),
              ("slope_std_deg", table["slope_std_deg"] > 0, "a std > 0 deg"),
              ("segment_end_m", table["segment_end_m"] > table["segment_start_m"], "> segment_start_m"),
              (SPREAD_COLUMN, table[SPREAD_COLUMN] >= 0, "a spread >= 0 deg"))
    for column, ok, expected in checks:
        bad = ~ok.to_numpy()
        if bad.any():
            row = table[bad].iloc[0]
            raise ValueError(f"{path}: column {column} on edge {row['edge']!r} (segment at {row['segment_start_m']} m) "
                             f"= {row[column]!r}; expected {expected}")
    return table.sort_values(["edge", "segment_start_m"], kind="stable").reset_index(drop=True)
