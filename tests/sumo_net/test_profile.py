"""Vertical profile: continuity, closed-form parabola, end elevation, limits."""

import numpy as np
import pytest

from sumo_net.profile import VerticalProfile


def test_grade_is_continuous_through_vertical_curves():
    p = VerticalProfile([0, 8, -6, 2], [300, 1000, 800, 400], [100, 200, 150])
    s = np.linspace(0, p.length_m, 250001)
    g = p.grade(s)
    steepest = max(0.08 / 100, 0.14 / 200, 0.08 / 150)
    assert np.abs(np.diff(g)).max() <= steepest * (s[1] - s[0]) * 1.0001
    assert g[0] == 0 and g[-1] == pytest.approx(0.02)
    # elevation is the integral of grade, and dz/ds = g
    z = p.elevation(s)
    integral = np.concatenate([[0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(s))])
    assert z == pytest.approx(integral, abs=1e-6)


def test_vertical_curve_is_the_parabola_tangent_to_both_grades():
    g1, g2, length, pvi, z0 = 0.05, -0.03, 200.0, 500.0, 100.0
    p = VerticalProfile([5, -3], [pvi, 400], [length], z0_m=z0)
    x = np.linspace(0, length, 41)
    s = pvi - length / 2 + x
    expected = z0 + g1 * (pvi - length / 2) + g1 * x + (g2 - g1) / (2 * length) * x**2
    assert p.elevation(s) == pytest.approx(expected, abs=1e-9)
    assert p.slope_deg(np.array([pvi]))[0] == pytest.approx(np.degrees(np.arctan((g1 + g2) / 2)))


def test_end_elevation_is_sum_of_grade_times_tangent():
    grades, lengths = [0, 3, -2, 4, 0], [300, 800, 700, 600, 500]
    p = VerticalProfile(grades, lengths, [200] * 4, z0_m=50.0)
    assert p.end_elevation_m == pytest.approx(50 + sum(g / 100 * length for g, length in zip(grades, lengths)))
    assert p.elevation(np.array([p.length_m]))[0] == pytest.approx(p.end_elevation_m)


@pytest.mark.parametrize(
    "args, message",
    [
        (([0, 40], [100, 100], [50]), "grade_pct = 40"),
        (([0, 5], [100, -1], [50]), "length_m = -1"),
        (([0, 5], [100, 100], [150]), "vertical curve 0 length 150"),
        (([0, 5], [100, 100], []), "one vertical curve per grade change"),
    ],
)
def test_bad_profiles_name_the_value(args, message):
    with pytest.raises(ValueError, match=message):
        VerticalProfile(*args, source="spec.toml: road 'r'")
