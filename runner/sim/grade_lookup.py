"""The grade map under each truck: ``[estimation] grade_map`` looked up at the trucks' positions every step.

A grade map (:mod:`analysis.gradmap.gradmap_file`) holds per segment j
[p₀, p₁) of an edge a slope β_j, its stated std σ_j and the spread s_j of the
slope inside it (deg).  A truck whose front is at lane position p on edge e,
of length ℓ_truck, is read at its centre c = p − ℓ_truck / 2, clamped to e's
first segment while the centre is still on the previous edge (the map is
laid at truck centres, where SUMO's chord slope of the truck is measured).
Within the segment j holding c,

    map_grade_rad     = radians(β(c)),  β linear between the centres of e's mapped segments
                        (constant beyond the first and the last),
    map_grade_std_rad = radians(√(σ_j² + s_j²)),

the std of the map's value at a point: the segment mean's own uncertainty
and the slope's variation inside the segment, which a segment mean does not
represent.  Both are NaN on an edge the map does not hold and in a segment
it lacks (without passes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import sumolib

from analysis.gradmap import SPREAD_COLUMN, read_grade_map


class GradeMapLookup:
    """Per edge the segment starts, ends and slopes of a grade map, for lookups by edge code and lane position.

    Parameters
    ----------
    table : DataFrame
        A checked grade map (:func:`analysis.gradmap.read_grade_map`).
    source : str
        Where it came from (for messages).
    """

    def __init__(self, table: pd.DataFrame, source: str):
        self.source = source
        self.edges_: dict[str, tuple[np.ndarray, ...]] = {
            str(edge): (rows["segment_start_m"].to_numpy(float), rows["segment_end_m"].to_numpy(float),
                        np.radians(rows["slope_deg"].to_numpy(float)),
                        np.radians(np.hypot(rows["slope_std_deg"].to_numpy(float),
                                            rows[SPREAD_COLUMN].to_numpy(float))))
            for edge, rows in table.groupby("edge", sort=True)}
        self.by_code_: list[tuple[np.ndarray, ...] | None] = []

    @classmethod
    def read(cls, path: str | Path) -> GradeMapLookup:
        """The lookup of a grade map file (ValueError / FileNotFoundError naming the file and what is wrong)."""
        return cls(read_grade_map(path), str(path))

    def check_edges(self, net_file: str | Path) -> None:
        """ValueError naming the map's edges the network of ``net_file`` lacks and some that it has."""
        net_edges = {e.getID() for e in sumolib.net.readNet(str(net_file), withInternal=False).getEdges()}
        missing = sorted(set(self.edges_) - net_edges)
        if missing:
            shown = ", ".join(missing[:5]) + (f" … ({len(missing)} in all)" if len(missing) > 5 else "")
            raise ValueError(f"[estimation] grade_map = {self.source}: edge(s) {shown} not in the network {net_file}; "
                             f"its edges: {', '.join(sorted(net_edges)[:8])} … ({len(net_edges)} in all)")

    def _profile(self, code: int, edge_names: list[str]) -> tuple[np.ndarray, ...] | None:
        while len(self.by_code_) < len(edge_names):  # the reader numbers edges as trucks reach them
            self.by_code_.append(self.edges_.get(edge_names[len(self.by_code_)]))
        return self.by_code_[code]

    def read_slopes(self, active: np.ndarray, edge_code: np.ndarray, edge_names: list[str], lane_pos_m: np.ndarray,
                    half_length_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``map_grade_rad`` and ``map_grade_std_rad`` of every slot (module docstring; NaN when inactive).

        ``edge_names`` grows only at its end (the fleet reader's edge codes), so profiles are cached by code.
        """
        slots = np.flatnonzero(active)
        profiles = [self._profile(int(code), edge_names) for code in range(int(edge_code[slots].max(initial=-1)) + 1)]
        return _slopes_at(len(active), slots, edge_code[slots], profiles, lane_pos_m, half_length_m)

    def rows_slopes(self, edge_code: np.ndarray, edge_names: list[str], lane_pos_m: np.ndarray,
                    half_length_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The same for recorded rows: their edges as codes into ``edge_names`` (a chunk's dictionary)."""
        profiles = [self.edges_.get(str(name)) for name in edge_names]
        return _slopes_at(len(edge_code), np.arange(len(edge_code)), edge_code, profiles, lane_pos_m, half_length_m)


def _slopes_at(n: int, rows: np.ndarray, codes: np.ndarray, profiles: list, lane_pos_m: np.ndarray,
               half_length_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Slope and std (rad) of ``rows`` of n on the edge profiles by code; NaN elsewhere (module docstring)."""
    grade, std = np.full(n, np.nan), np.full(n, np.nan)
    for code in np.unique(codes):
        profile = profiles[int(code)]
        if profile is None:
            continue
        starts, ends, slope, slope_std = profile
        here = rows[codes == code]
        centre = np.maximum(lane_pos_m[here] - half_length_m[here], starts[0])
        j = np.clip(np.searchsorted(starts, centre, side="right") - 1, 0, len(starts) - 1)
        inside = centre <= ends[j]
        grade[here] = np.where(inside, np.interp(centre, 0.5 * (starts + ends), slope), np.nan)
        std[here] = np.where(inside, slope_std[j], np.nan)
    return grade, std
