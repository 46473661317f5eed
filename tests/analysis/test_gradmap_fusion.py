"""analysis.gradmap without SUMO: the RTS smoother and the fusion against closed forms, on synthetic passes.

The synthetic network is laid out by hand (:class:`RoadNetwork` is a plain
dataclass): an open road of two edges and a loop edge that starts and ends at
one node.  Passes carry known per-trip biases and noise.  Checked: the
smoother against the textbook two-step case, the fusion against the
generalised least-squares solution with the biases marginalised out
(computed here independently), the loop's elevation closure removing a bias
common to every trip, recovery within the stated uncertainty, and the
accuracy curve falling with passes.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.gradmap.curve import ALL_CLASSES, accuracy_against_passes, bootstrap_rmse, first_passes
from analysis.gradmap.fusion import FusionSettings, fuse
from analysis.gradmap.network import RoadNetwork, check_segment_length, mean_over, segment_bounds
from analysis.gradmap.smoother import rts_random_walk

SEGMENT_M = 50.0


def synthetic_network(open_segments: int = 4, loop_segments: int = 20) -> RoadNetwork:
    """Edges ``a`` (n0 → n1) and ``b`` (n1 → n2) of ``open_segments`` each, and loop edge ``loop`` (n3 → n3)."""
    rows, edges = [], []
    truth_rng = np.random.default_rng(1)
    for edge, start, end, n in (("a", "n0", "n1", open_segments), ("b", "n1", "n2", open_segments),
                                ("loop", "n3", "n3", loop_segments)):
        truth = truth_rng.normal(0.0, 2.0, n)
        if edge == "loop":
            truth -= truth.mean()  # a loop closes: its slopes integrate to zero height
        for j in range(n):
            rows.append((edge, j, j * SEGMENT_M, (j + 1) * SEGMENT_M, SEGMENT_M, truth[j]))
        edges.append((edge, start, end, n * SEGMENT_M))
    segments = pd.DataFrame(rows, columns=["edge", "segment", "segment_start_m", "segment_end_m", "length_m",
                                           "truth_slope_deg"])
    edge_table = pd.DataFrame(edges, columns=["edge", "from_node", "to_node", "length_m"]).set_index("edge", drop=False)
    classes = pd.DataFrame({"edge": ["a", "b", "loop"], "route_class": ["open", "open", "loop"]})
    nodes = pd.Series({"n0": 0.0, "n1": 0.0, "n2": 0.0, "n3": 0.0})
    return RoadNetwork(segments, edge_table, nodes, classes, SEGMENT_M)


def synthetic_passes(network: RoadNetwork, edges: list[str], trips: int, passes_per_trip: int, bias_deg: np.ndarray,
                     noise_deg: float, seed: int) -> pd.DataFrame:
    """Each trip drives ``edges`` ``passes_per_trip`` times; y = truth + bias of the trip + noise (rad)."""
    rng = np.random.default_rng(seed)
    rows = network.segments.index[network.segments["edge"].isin(edges)].to_numpy()
    truth = np.radians(network.segments["truth_slope_deg"].to_numpy()[rows])
    parts = []
    for trip in range(trips):
        for lap in range(passes_per_trip):
            t0 = 1000.0 * lap + 10.0 * trip
            parts.append(pd.DataFrame({
                "run": "syn", "trip": f"trip{trip}", "truck": f"truck{trip % max(trips // 2, 1)}",
                "pass": f"trip{trip}/{lap}", "segment_row": rows, "t_s": t0 + np.arange(len(rows)),
                "slope_rad": truth + np.radians(bias_deg[trip]) + rng.normal(0.0, np.radians(noise_deg), len(rows)),
                "var_rad2": np.radians(noise_deg) ** 2, "coverage": 1.0}))
    return pd.concat(parts, ignore_index=True)


def marginal_gls(observations: pd.DataFrame, noise_var: float, bias_var: float) -> tuple[np.ndarray, np.ndarray]:
    """m̂ = (AᵀΣ⁻¹A)⁻¹AᵀΣ⁻¹y and diag (AᵀΣ⁻¹A)⁻¹ with Σ = σ_e² I + σ_b² Z Zᵀ (biases marginalised), by segment row."""
    segments, seg = np.unique(observations["segment_row"], return_inverse=True)
    _, trip = np.unique(observations["trip"], return_inverse=True)
    A = np.eye(len(segments))[seg]
    Z = np.eye(trip.max() + 1)[trip]
    sigma_inv = np.linalg.inv(noise_var * np.eye(len(seg)) + bias_var * Z @ Z.T)
    information = A.T @ sigma_inv @ A
    cov = np.linalg.inv(information)
    return cov @ A.T @ sigma_inv @ observations["slope_rad"].to_numpy(), np.diag(cov)


def test_rts_on_two_steps_is_the_textbook_smoother():
    """Step 0 (β̂=0, P=1), step 1 (β̂=1, P=0.5), q Δt = 1: C = 1/2, β̂₀ = 1/2, P₀ = 1 + ¼ (0.5 − 2) = 0.625."""
    mean, var = rts_random_walk(np.array([[0.0], [1.0]]), np.array([[1.0], [0.5]]), np.array([[1.0], [np.nan]]), 1.0)
    np.testing.assert_allclose(mean[:, 0], [0.5, 1.0])
    np.testing.assert_allclose(var[:, 0], [0.625, 0.5])


def test_rts_carries_over_missing_steps_and_keeps_tracks_apart():
    """A NaN step in track 0 is skipped (its Δt adds to the gap); track 1 is smoothed on its own."""
    mean = np.array([[0.0, 5.0], [np.nan, 5.0], [1.0, 5.0]])
    var = np.array([[1.0, 2.0], [np.nan, 2.0], [0.5, 2.0]])
    dt = np.array([[0.5, 1.0], [0.5, 1.0], [np.nan, np.nan]])
    smooth, smooth_var = rts_random_walk(mean, var, dt, 1.0)
    np.testing.assert_allclose(smooth[[0, 2], 0], [0.5, 1.0])   # gap 0.5 + 0.5 = 1 s: the case above
    np.testing.assert_allclose(smooth_var[[0, 2], 0], [0.625, 0.5])
    assert np.isnan(smooth[1, 0]) and np.isnan(smooth_var[1, 0])
    np.testing.assert_allclose(smooth[:, 1], 5.0)              # a constant track stays constant
    assert smooth_var[2, 1] == 2.0 and np.all(np.diff(smooth_var[:, 1]) > 0)  # earlier steps gain more from the future
    with pytest.raises(ValueError, match="spectral density"):
        rts_random_walk(mean, var, dt, 0.0)


def test_one_segment_fuses_to_the_mean_with_the_closed_form_std():
    """y_t = m + b_t + e_t, one pass per trip: m̂ = mean y, Var m̂ = (σ_e² + σ_b²) / T (closure adds nothing)."""
    network = synthetic_network(open_segments=1)
    observations = synthetic_passes(network, ["a"], trips=12, passes_per_trip=1,
                                    bias_deg=np.random.default_rng(2).normal(0, 0.4, 12), noise_deg=0.2, seed=3)
    settings = FusionSettings(noise_std_deg=0.2, bias_std_deg=0.4, iterations=0)
    fused = fuse(observations, network, settings)
    assert len(fused.segments) == 1
    np.testing.assert_allclose(fused.segments["slope_rad"].iloc[0], observations["slope_rad"].mean(), rtol=1e-6)
    expected_std = np.sqrt((np.radians(0.2) ** 2 + np.radians(0.4) ** 2) / 12)
    np.testing.assert_allclose(fused.segments["slope_std_rad"].iloc[0], expected_std, rtol=1e-5)
    assert fused.segments["passes"].iloc[0] == 12 and fused.segments["trucks"].iloc[0] == 6
    assert fused.segments["spread_rad"].iloc[0] == 0.0   # the passes carry no within-segment spread


def test_open_road_fusion_is_the_gls_with_biases_marginalised():
    """Several segments and repeated passes per trip: the joint solve equals the marginal GLS, mean and std."""
    network = synthetic_network(open_segments=3)
    bias = np.random.default_rng(4).normal(0.0, 0.5, 6)
    observations = synthetic_passes(network, ["a", "b"], trips=6, passes_per_trip=3, bias_deg=bias, noise_deg=0.3,
                                    seed=5)
    fused = fuse(observations, network, FusionSettings(noise_std_deg=0.3, bias_std_deg=0.5, iterations=0))
    mean, var = marginal_gls(observations, np.radians(0.3) ** 2, np.radians(0.5) ** 2)
    assert len(fused.segments) == 6
    # the edges' closure ties two free nodes with a 1 km prior: it moves nothing beyond 1e-5 relative
    np.testing.assert_allclose(fused.segments["slope_rad"], mean, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(fused.segments["slope_std_rad"], np.sqrt(var), rtol=1e-4)


def test_the_loop_closure_removes_a_bias_every_trip_shares():
    """Every trip's bias is +0.5° (the fleet mean is not zero).  From the open road alone the map keeps most of
    it (only the zero-mean prior pulls); with the same trips' loop passes the closure (slopes integrating to zero
    height) finds the biases, and the open road is corrected too."""
    network = synthetic_network()
    observations = synthetic_passes(network, ["a", "b", "loop"], trips=8, passes_per_trip=2, bias_deg=np.full(8, 0.5),
                                    noise_deg=0.2, seed=6)
    settings = FusionSettings(noise_std_deg=0.2, bias_std_deg=0.3, iterations=0)
    on_loop = network.segments["edge"].to_numpy()[observations["segment_row"]] == "loop"

    def mean_error(fused):
        table = fused.segments.merge(network.segments, left_on="segment_row", right_index=True)
        error = np.degrees(table["slope_rad"]) - table["truth_slope_deg"]
        return error[table["edge"] == "loop"].mean(), error[table["edge"] != "loop"].mean()

    _, open_alone = mean_error(fuse(observations[~on_loop], network, settings))
    fused = fuse(observations, network, settings)
    loop, open_with_loop = mean_error(fused)
    level_std_deg = np.degrees(settings.closure_std_m / network.edges.at["loop", "length_m"])  # 0.029°
    assert open_alone > 0.3
    assert abs(loop) < 3 * level_std_deg and abs(open_with_loop) < 3 * level_std_deg + 0.05
    np.testing.assert_allclose(np.degrees(fused.biases["bias_rad"]), 0.5, atol=3 * level_std_deg + 0.05)


def test_known_biases_and_noise_are_recovered_within_the_stated_uncertainty():
    """Biases N(0, 0.4°), noise 0.25°, σs fitted from the data: the standardised map errors have RMS ≈ 1,
    ≥ 90 % lie within 2σ, the fitted σs are near the drawn ones, and each trip's bias is found."""
    network = synthetic_network(open_segments=10, loop_segments=40)
    bias = np.random.default_rng(7).normal(0.0, 0.4, 16)
    observations = synthetic_passes(network, ["a", "b", "loop"], trips=16, passes_per_trip=2, bias_deg=bias,
                                    noise_deg=0.25, seed=8)
    fused = fuse(observations, network)
    table = fused.segments.merge(network.segments, left_on="segment_row", right_index=True)
    z = (np.degrees(table["slope_rad"]) - table["truth_slope_deg"]) / np.degrees(table["slope_std_rad"])
    assert len(z) == 60
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.3
    assert np.mean(np.abs(z) < 2.0) >= 0.9
    assert np.degrees(fused.noise_std_rad) == pytest.approx(0.25, rel=0.1)
    assert np.degrees(fused.bias_std_rad) == pytest.approx(np.sqrt(np.mean(bias**2)), rel=0.3)
    found = np.degrees(fused.biases["bias_rad"].to_numpy())
    drawn = bias[[int(name.removeprefix("trip")) for name in fused.biases["trip"]]]
    assert np.max(np.abs(found - drawn) / np.degrees(fused.biases["bias_std_rad"])) < 4.0
    assert np.sqrt(np.mean((found - drawn) ** 2)) < 0.1


def test_the_maps_rmse_falls_with_passes():
    """20 trips over the loop and the road: RMSE(1) > RMSE(5) > RMSE(20) in every class, the bands hold the RMSE."""
    network = synthetic_network()
    observations = synthetic_passes(network, ["a", "b", "loop"], trips=20, passes_per_trip=1,
                                    bias_deg=np.random.default_rng(9).normal(0, 0.4, 20), noise_deg=0.3, seed=10)
    fused = fuse(observations, network)
    curve = accuracy_against_passes(observations, network, fused, FusionSettings(), resamples=400)
    assert set(curve["passes"]) == {1, 2, 3, 5, 10, 20}
    assert set(curve["route_class"]) == {"open", "loop", ALL_CLASSES}
    for route_class, group in curve.groupby("route_class"):
        rmse = group.set_index("passes")["rmse_deg"]
        assert rmse[1] > rmse[5] > rmse[20], route_class
    assert ((curve["rmse_ci_low"] <= curve["rmse_deg"]) & (curve["rmse_deg"] <= curve["rmse_ci_high"])).all()
    assert (curve.groupby("route_class")["stated_std_deg"].apply(lambda s: s.is_monotonic_decreasing)).all()


def test_first_passes_takes_each_segments_earliest():
    network = synthetic_network(open_segments=2)
    observations = synthetic_passes(network, ["a"], trips=3, passes_per_trip=2, bias_deg=np.zeros(3),
                                    noise_deg=0.1, seed=11)
    two = first_passes(observations, 2)
    assert len(two) == 2 * 2
    assert set(two["pass"]) == {"trip0/0", "trip1/0"}


def test_bootstrap_band_of_equal_errors_is_a_point():
    low, high = bootstrap_rmse(np.full(10, 0.3), 50, np.random.default_rng(0))
    assert low == pytest.approx(0.3) and high == pytest.approx(0.3)


def test_segments_and_truth_means():
    """An edge of 120 m in 50 m segments: [0, 50), [50, 120]; the mean of a ramp over a segment is its midpoint's."""
    np.testing.assert_allclose(segment_bounds(120.0, 50.0), [0.0, 50.0, 120.0])
    np.testing.assert_allclose(segment_bounds(20.0, 50.0), [0.0, 20.0])
    ramp = mean_over(np.array([0.0, 100.0]), np.array([0.0, 1.0]), np.array([0.0, 50.0]), np.array([50.0, 100.0]))
    np.testing.assert_allclose(ramp, [0.25, 0.75])


@pytest.mark.parametrize("bad", [0, -5.0, float("nan"), True, "50"])
def test_a_segment_length_not_above_zero_is_refused(bad):
    with pytest.raises(ValueError, match=r"--segment-m .*must be a number > 0"):
        check_segment_length(bad)


def test_fusing_nothing_is_refused():
    network = synthetic_network()
    with pytest.raises(ValueError, match="no pass measurements"):
        fuse(synthetic_passes(network, ["a"], 1, 1, np.zeros(1), 0.1, 0).iloc[:0], network)
