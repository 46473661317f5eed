"""Vertical profile: constant grades joined by parabolic vertical curves.

The profile is a list of tangents (grade g_i over horizontal length L_i) that
meet at points of vertical intersection (PVI) at stations S_i.  Around each
PVI a symmetric parabolic vertical curve of length V_i replaces the kink, so
the grade is continuous and piecewise linear in the station s:

    g(s) = g_{i-1} + (g_i − g_{i-1}) · (s − S_i + V_i/2) / V_i   for |s − S_i| ≤ V_i/2

and z(s) = z₀ + ∫₀ˢ g.  A symmetric parabola keeps the tangents' elevations
at both of its ends, so the profile ends at z₀ + Σ g_i L_i.  Slope angle
β = arctan g.
"""

from __future__ import annotations

import numpy as np

#: Steepest grade accepted on a truck road, percent.
MAX_GRADE_PCT = 15.0


class VerticalProfile:
    """Grades joined by parabolic vertical curves.

    Parameters
    ----------
    grades_pct : sequence of float
        Grade of each tangent, percent (positive uphill).
    lengths_m : sequence of float
        Horizontal length of each tangent between PVIs (first from the start,
        last to the end), m.
    curve_lengths_m : sequence of float
        Length of the vertical curve at each of the ``len(grades) − 1`` PVIs, m.
    z0_m : float
        Elevation at the start, m.
    source : str
        Name used in error messages.

    Raises
    ------
    ValueError
        A grade steeper than ``MAX_GRADE_PCT``, a non-positive length, or a
        vertical curve longer than its two half-tangents allow.
    """

    def __init__(self, grades_pct, lengths_m, curve_lengths_m, z0_m: float = 0.0, source: str = "<profile>"):
        self.grades = np.asarray(grades_pct, dtype=float) / 100.0
        self.lengths_m = np.asarray(lengths_m, dtype=float)
        self.curve_lengths_m = np.asarray(curve_lengths_m, dtype=float)
        self.z0_m = float(z0_m)
        for i, g in enumerate(grades_pct):
            if not np.isfinite(g) or abs(g) > MAX_GRADE_PCT:
                raise ValueError(f"{source}: grade_pct = {g!r} of tangent {i} is steeper than ±{MAX_GRADE_PCT} %")
        for i, length in enumerate(self.lengths_m.tolist()):
            if not length > 0:
                raise ValueError(f"{source}: length_m = {length:g} of tangent {i} must be positive")
        if len(self.lengths_m) != len(self.grades) or len(self.curve_lengths_m) != len(self.grades) - 1:
            raise ValueError(f"{source}: need one length per grade and one vertical curve per grade change")
        self.pvi_m = np.cumsum(self.lengths_m)[:-1]
        room = np.minimum(self.lengths_m[:-1], self.lengths_m[1:])
        for i, (v, r) in enumerate(zip(self.curve_lengths_m.tolist(), room.tolist())):
            if not 0 < v <= r:
                raise ValueError(
                    f"{source}: vertical curve {i} length {v:g} m must be positive and at most the shorter "
                    f"adjacent tangent ({r:g} m)"
                )
        # Breakpoints of the piecewise-linear grade.
        self._knots = np.concatenate(
            [[0.0],
             np.column_stack([self.pvi_m - self.curve_lengths_m / 2, self.pvi_m + self.curve_lengths_m / 2]).ravel(),
             [self.length_m]]
        )
        self._knot_grades = np.concatenate([[self.grades[0]], _pairs(self.grades), [self.grades[-1]]])
        segment = np.diff(self._knots)
        mean_grades = 0.5 * (self._knot_grades[1:] + self._knot_grades[:-1])
        self._knot_z = self.z0_m + np.concatenate([[0.0], np.cumsum(mean_grades * segment)])

    @property
    def length_m(self) -> float:
        """Total horizontal length, m."""
        return float(self.lengths_m.sum())

    @property
    def end_elevation_m(self) -> float:
        """z at the end: z₀ + Σ g_i L_i, m."""
        return float(self._knot_z[-1])

    def grade(self, s_m: np.ndarray) -> np.ndarray:
        """Grade g(s) = dz/ds (fraction, not percent)."""
        return np.interp(s_m, self._knots, self._knot_grades)

    def slope_deg(self, s_m: np.ndarray) -> np.ndarray:
        """Slope angle β(s) = arctan g(s), degrees."""
        return np.degrees(np.arctan(self.grade(s_m)))

    def grade_rate(self, s_m: np.ndarray) -> np.ndarray:
        """dg/ds, 1/m: (g_i − g_{i−1})/V_i inside vertical curve i, else 0."""
        s = np.asarray(s_m, dtype=float)
        index = np.clip(np.searchsorted(self._knots, s, side="right") - 1, 0, len(self._knots) - 2)
        rise = np.diff(self._knot_grades)[index]
        run = np.diff(self._knots)[index]
        return np.divide(rise, run, out=np.zeros_like(rise), where=run > 0)

    def elevation(self, s_m: np.ndarray) -> np.ndarray:
        """Elevation z(s) = z₀ + ∫₀ˢ g, m (exact for the piecewise-linear grade)."""
        s = np.asarray(s_m, dtype=float)
        index = np.clip(np.searchsorted(self._knots, s, side="right") - 1, 0, len(self._knots) - 2)
        ds = s - self._knots[index]
        rate = self.grade_rate(s)
        return self._knot_z[index] + self._knot_grades[index] * ds + 0.5 * rate * ds**2


def _pairs(grades: np.ndarray) -> np.ndarray:
    """Grades at the two ends of each vertical curve: (g0, g1), (g1, g2), …"""
    return np.column_stack([grades[:-1], grades[1:]]).ravel()
