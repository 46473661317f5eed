"""Horizontal alignment: straights, circular arcs and clothoid transitions.

A road's plan view is a chain of elements whose signed curvature κ (1/m,
positive turning left) is linear in the arc length s inside each element:

* straight: κ = 0,
* arc of radius R turning left or right: κ = ±1/R,
* clothoid (Euler spiral): κ goes linearly from the curvature at the end of
  the previous element to the curvature at the start of the next one, so the
  curvature is continuous through it: κ(s) = κ₀ + (κ₁ − κ₀)·s/L.

The heading is θ(s) = θ₀ + ∫κ ds (exactly quadratic inside an element) and the
position is x(s) = x₀ + ∫cos θ ds, y(s) = y₀ + ∫sin θ ds, integrated here with
the composite Simpson rule on a fine grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Smallest radius a commercial truck can turn on, m (wall-to-wall turning
#: circle of a 40 t tractor-trailer is about 12.5 m radius).
MIN_TRUCK_RADIUS_M = 12.5


@dataclass(frozen=True)
class Piece:
    """One element with linear curvature.

    Attributes
    ----------
    length_m : float
        Arc length L of the element, m.
    kappa_start, kappa_end : float
        Signed curvature at its start and end, 1/m (positive = left turn).
    kind : str
        ``"straight"``, ``"arc"`` or ``"clothoid"``.
    """

    length_m: float
    kappa_start: float
    kappa_end: float
    kind: str


@dataclass(frozen=True)
class PlanSample:
    """Plan view sampled at stations ``s_m`` (all arrays of one shape).

    Attributes
    ----------
    s_m : ndarray
        Stations (horizontal arc length from the start), m.
    x_m, y_m : ndarray
        Position, m.
    heading_rad : ndarray
        Direction of travel, rad counter-clockwise from +x (east).
    curvature_1pm : ndarray
        Signed curvature κ, 1/m, positive turning left.
    """

    s_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    curvature_1pm: np.ndarray


def element_pieces(elements: list[dict], source: str, min_radius_m: float = MIN_TRUCK_RADIUS_M) -> list[Piece]:
    """Turn a list of element tables (as in a spec file) into :class:`Piece` s.

    Element tables:

    * ``{type = "straight", length_m = L}``
    * ``{type = "arc", radius_m = R, angle_deg = A, turn = "left"|"right"}``
      (length R·A)
    * ``{type = "clothoid", length_m = L}`` — curvature linear between its
      neighbours' adjoining curvatures (zero at either end of the road)
    * ``{type = "serpentine", radius_m = R, angle_deg = A, count = n,
      turn = "left"|"right", transition_m = T}`` — n arcs of angle A turning
      alternately (first one to ``turn``), joined by clothoids of length 2T
      that reverse the curvature (or, with ``leg_m = S``, by clothoid T,
      straight leg S, clothoid T), with clothoids of length T at both ends.

    Raises
    ------
    ValueError
        Unknown type, missing or non-positive value, radius below
        ``min_radius_m``; the message names ``source``, the element index,
        the field and the value.
    """
    expanded: list[tuple[str, float, float]] = []  # (kind, length, kappa or nan for clothoid)
    for index, element in enumerate(elements):
        where = f"{source}: element {index}"
        if not isinstance(element, dict):
            raise ValueError(f"{where} = {element!r} must be a table {{type = ..., ...}}")
        if "type" not in element:
            raise ValueError(f"{where}: missing field 'type' (one of the elements straight, arc, clothoid, "
                             "serpentine)")
        kind = element["type"]
        if kind == "straight":
            _check_keys(element, {"type", "length_m"}, where)
            expanded.append(("straight", _positive(element, "length_m", where), 0.0))
        elif kind == "clothoid":
            _check_keys(element, {"type", "length_m"}, where)
            expanded.append(("clothoid", _positive(element, "length_m", where), np.nan))
        elif kind == "arc":
            _check_keys(element, {"type", "radius_m", "angle_deg", "turn"}, where)
            kappa = _signed_curvature(element, where, min_radius_m)
            angle = np.radians(_positive(element, "angle_deg", where))
            expanded.append(("arc", angle / abs(kappa), kappa))
        elif kind == "serpentine":
            _check_keys(element, {"type", "radius_m", "angle_deg", "turn", "count", "transition_m", "leg_m"}, where)
            kappa = _signed_curvature(element, where, min_radius_m)
            angle = np.radians(_positive(element, "angle_deg", where))
            count = int(_positive(element, "count", where))
            transition = _positive(element, "transition_m", where)
            leg = _positive(element, "leg_m", where) if "leg_m" in element else 0.0
            expanded.append(("clothoid", transition, np.nan))
            for turn in range(count):
                if turn and leg:
                    expanded += [("clothoid", transition, np.nan), ("straight", leg, 0.0),
                                 ("clothoid", transition, np.nan)]
                elif turn:
                    expanded.append(("clothoid", 2.0 * transition, np.nan))
                expanded.append(("arc", angle / abs(kappa), kappa * (-1) ** turn))
            expanded.append(("clothoid", transition, np.nan))
        else:
            raise ValueError(f"{where}: unknown element type {kind!r} (straight, arc, clothoid, serpentine)")
    pieces = []
    for i, (kind, length, kappa) in enumerate(expanded):
        if kind != "clothoid":
            pieces.append(Piece(length, kappa, kappa, kind))
            continue
        before = expanded[i - 1][2] if i > 0 else 0.0
        after = expanded[i + 1][2] if i + 1 < len(expanded) else 0.0
        if np.isnan(before) or np.isnan(after):
            raise ValueError(f"{source}: two clothoids in a row at element {i}; put an arc or straight between them")
        pieces.append(Piece(length, before, after, kind))
    return pieces


def _check_keys(element: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(element) - allowed)
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} (= {element[unknown[0]]!r}) "
                         f"for type {element.get('type')!r}")


def finite_number(value: object) -> float | None:
    """``value`` as a finite float; None for a bool, a non-number, NaN, ±inf or an int too large for a float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _positive(element: dict, key: str, where: str) -> float:
    if key not in element:
        raise ValueError(f"{where}: missing field '{key}'")
    value = finite_number(element[key])
    if value is None or value <= 0:
        raise ValueError(f"{where}: field '{key}' = {element[key]!r} must be a positive number")
    return value


def _signed_curvature(element: dict, where: str, min_radius_m: float) -> float:
    radius = _positive(element, "radius_m", where)
    if radius < min_radius_m:
        raise ValueError(
            f"{where}: field 'radius_m' = {radius!r} is below the smallest radius a truck can turn ({min_radius_m} m)"
        )
    turn = element.get("turn")
    if turn not in ("left", "right"):
        raise ValueError(f"{where}: field 'turn' = {turn!r} must be 'left' or 'right'")
    return (1.0 if turn == "left" else -1.0) / radius


class Alignment:
    """A plan-view chain of pieces starting at a given pose.

    Parameters
    ----------
    pieces : list of Piece
    x0_m, y0_m, heading0_rad : float
        Start pose.
    """

    def __init__(self, pieces: list[Piece], x0_m: float = 0.0, y0_m: float = 0.0, heading0_rad: float = 0.0):
        self.pieces = pieces
        self.x0_m = x0_m
        self.y0_m = y0_m
        self.heading0_rad = heading0_rad
        self.bounds_m = np.concatenate([[0.0], np.cumsum([p.length_m for p in pieces])])

    @property
    def length_m(self) -> float:
        """Total horizontal length, m."""
        return float(self.bounds_m[-1])

    def curvature(self, s_m: np.ndarray) -> np.ndarray:
        """Signed curvature κ(s), 1/m (right-continuous at element joints)."""
        index, local = self._locate(s_m)
        k0 = np.array([p.kappa_start for p in self.pieces])[index]
        k1 = np.array([p.kappa_end for p in self.pieces])[index]
        lengths = np.diff(self.bounds_m)[index]
        return k0 + (k1 - k0) * local / lengths

    def heading(self, s_m: np.ndarray) -> np.ndarray:
        """Heading θ(s) = θ₀ + ∫₀ˢ κ, rad (exact: quadratic inside each element)."""
        k0 = np.array([p.kappa_start for p in self.pieces])
        k1 = np.array([p.kappa_end for p in self.pieces])
        lengths = np.diff(self.bounds_m)
        turned = np.concatenate([[0.0], np.cumsum(0.5 * (k0 + k1) * lengths)])
        index, local = self._locate(s_m)
        return (
            self.heading0_rad
            + turned[index]
            + k0[index] * local
            + 0.5 * (k1[index] - k0[index]) * local**2 / lengths[index]
        )

    def sample(self, step_m: float) -> PlanSample:
        """Sample the plan at stations every ≤ ``step_m`` (element joints included).

        Positions are integrated with composite Simpson on a grid 8× finer
        than ``step_m``; the error is far below a millimetre for
        ``step_m`` ≤ 5 m and radii ≥ 12 m.
        """
        stations = self.stations(step_m)
        fine = _refine(stations, 8)
        theta = self.heading(fine)
        x = self.x0_m + _cumulative_simpson(np.cos(theta), fine)
        y = self.y0_m + _cumulative_simpson(np.sin(theta), fine)
        keep = slice(None, None, 8)
        return PlanSample(stations, x[keep], y[keep], theta[keep], self.curvature(stations))

    def stations(self, step_m: float) -> np.ndarray:
        """Stations every ≤ ``step_m`` inside each element, joints included."""
        parts = [
            np.linspace(a, b, int(np.ceil((b - a) / step_m - 1e-9)) + 1)[:-1]
            for a, b in zip(self.bounds_m[:-1], self.bounds_m[1:])
        ]
        return np.concatenate([*parts, [self.length_m]])

    def _locate(self, s_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s_m, dtype=float)
        index = np.clip(np.searchsorted(self.bounds_m, s, side="right") - 1, 0, len(self.pieces) - 1)
        return index, s - self.bounds_m[index]


def _refine(stations: np.ndarray, factor: int) -> np.ndarray:
    """Insert ``factor − 1`` equally spaced points in every interval (factor even)."""
    a, b = stations[:-1, None], stations[1:, None]
    t = np.arange(factor)[None, :] / factor
    return np.concatenate([(a + (b - a) * t).ravel(), stations[-1:]])


def _cumulative_simpson(values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """∫ values d(grid) from grid[0] to every grid point (grid pairs of equal spacing).

    Composite Simpson on each pair of intervals, the midpoint value by the
    trapezoid–Simpson correction; exact to O(h⁴).
    """
    h = np.diff(grid)
    trapezoid = 0.5 * (values[1:] + values[:-1]) * h
    out = np.concatenate([[0.0], np.cumsum(trapezoid)])
    # Simpson over pairs (i, i+1, i+2) with equal spacing replaces the two trapezoids.
    pair_start = np.arange(0, len(grid) - 2, 2)
    hp = h[pair_start]
    simpson = hp / 3.0 * (values[pair_start] + 4 * values[pair_start + 1] + values[pair_start + 2])
    even = np.concatenate([[0.0], np.cumsum(simpson)])
    out[0 : 2 * len(even) : 2] = even
    # Odd points: Simpson value at the pair start plus a quadratic-fit partial integral.
    odd = pair_start + 1
    partial = hp / 12.0 * (5 * values[pair_start] + 8 * values[odd] - values[pair_start + 2])
    out[odd] = even[:-1] + partial
    return out
