"""Plan geometry against closed forms: arcs, clothoids (Fresnel integrals), serpentines."""

import numpy as np
import pytest
from scipy.special import fresnel

from sumo_net.alignment import MIN_TRUCK_RADIUS_M, Alignment, element_pieces


def _alignment(elements, **pose):
    return Alignment(element_pieces(elements, "test"), **pose)


def test_arc_end_point_and_length_match_the_circle():
    radius, angle = 150.0, 75.0
    a = _alignment([{"type": "arc", "radius_m": radius, "angle_deg": angle, "turn": "left"}])
    plan = a.sample(5.0)
    phi = np.radians(angle)
    assert a.length_m == pytest.approx(radius * phi)
    assert plan.x_m[-1] == pytest.approx(radius * np.sin(phi), abs=1e-6)
    assert plan.y_m[-1] == pytest.approx(radius * (1 - np.cos(phi)), abs=1e-6)
    # every sample lies on the circle around (0, R)
    assert np.hypot(plan.x_m, plan.y_m - radius) == pytest.approx(np.full(len(plan.x_m), radius), abs=1e-6)
    assert np.all(np.diff(plan.s_m) <= 5.0 + 1e-9)


def test_right_turn_mirrors_left_turn():
    left = _alignment([{"type": "arc", "radius_m": 80, "angle_deg": 40, "turn": "left"}]).sample(2.0)
    right = _alignment([{"type": "arc", "radius_m": 80, "angle_deg": 40, "turn": "right"}]).sample(2.0)
    assert right.y_m == pytest.approx(-left.y_m, abs=1e-9)
    assert right.curvature_1pm == pytest.approx(-left.curvature_1pm)


def test_clothoid_from_straight_follows_the_fresnel_integrals():
    # κ(s) = s / (R L), θ = s²/(2RL):  x = a C(s/a), y = a S(s/a) with a = √(π R L)
    radius, length = 60.0, 80.0
    a = _alignment(
        [
            {"type": "clothoid", "length_m": length},
            {"type": "arc", "radius_m": radius, "angle_deg": 10, "turn": "left"},
        ]
    )
    plan = a.sample(4.0)
    inside = plan.s_m <= length
    scale = np.sqrt(np.pi * radius * length)
    fs, fc = fresnel(plan.s_m[inside] / scale)
    assert plan.x_m[inside] == pytest.approx(scale * fc, abs=1e-6)
    assert plan.y_m[inside] == pytest.approx(scale * fs, abs=1e-6)
    assert plan.heading_rad[inside][-1] == pytest.approx(length / (2 * radius))


def test_curvature_is_continuous_through_clothoids():
    elements = [
        {"type": "straight", "length_m": 100},
        {"type": "clothoid", "length_m": 50},
        {"type": "arc", "radius_m": 40, "angle_deg": 90, "turn": "left"},
        {"type": "clothoid", "length_m": 60},
        {"type": "arc", "radius_m": 50, "angle_deg": 90, "turn": "right"},
        {"type": "clothoid", "length_m": 40},
        {"type": "straight", "length_m": 50},
    ]
    a = _alignment(elements)
    s = np.linspace(0, a.length_m, 200001)
    kappa = a.curvature(s)
    steepest = max((1 / 40) / 50, (1 / 40 + 1 / 50) / 60, (1 / 50) / 40)  # largest |dκ/ds| of the clothoids
    assert np.abs(np.diff(kappa)).max() <= steepest * (s[1] - s[0]) * 1.0001
    assert kappa.max() == pytest.approx(1 / 40) and kappa.min() == pytest.approx(-1 / 50)
    # heading is the integral of curvature
    theta = a.heading(s)
    integral = np.concatenate([[0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))])
    assert theta == pytest.approx(integral, abs=1e-6)


def test_serpentine_turns_alternately_with_legs():
    pieces = element_pieces(
        [{"type": "serpentine", "radius_m": 40, "angle_deg": 137, "count": 3, "turn": "left", "transition_m": 30,
          "leg_m": 100}],
        "test",
    )
    arcs = [p for p in pieces if p.kind == "arc"]
    assert [np.sign(p.kappa_start) for p in arcs] == [1, -1, 1]
    assert [p.length_m for p in pieces if p.kind == "straight"] == [100, 100]
    a = Alignment(pieces)
    # hairpins of 137° plus two 30 m clothoids (21.5° each) turn by 180°
    hairpin = np.radians(137) + 30 / 40
    assert a.heading(np.array([a.length_m]))[0] == pytest.approx(hairpin)
    assert a.curvature(np.linspace(0, a.length_m, 5000)).max() == pytest.approx(1 / 40)


@pytest.mark.parametrize(
    "element, message",
    [
        ({"type": "arc", "radius_m": 8.0, "angle_deg": 30, "turn": "left"}, "radius_m' = 8.0"),
        ({"type": "arc", "radius_m": 50, "angle_deg": 30, "turn": "up"}, "'turn' = 'up'"),
        ({"type": "spiral", "length_m": 10}, "unknown element type 'spiral'"),
        ({"type": "straight", "length_m": -5}, "'length_m' = -5"),
        ({"type": "straight", "length": 5}, "unknown key 'length'"),
        ({"type": "serpentine", "radius_m": 11, "angle_deg": 120, "count": 2, "turn": "left", "transition_m": 20},
         "11"),
    ],
)
def test_bad_elements_name_field_and_value(element, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")) as err:
        element_pieces([{"type": "straight", "length_m": 10}, element], "spec.toml: road 'r'")
    assert "spec.toml: road 'r': element 1" in str(err.value)


def test_minimum_radius_is_a_truck_turning_radius():
    assert 11.0 <= MIN_TRUCK_RADIUS_M <= 15.0
    element_pieces([{"type": "arc", "radius_m": MIN_TRUCK_RADIUS_M, "angle_deg": 90, "turn": "left"}], "ok")
