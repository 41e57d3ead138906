"""The pair-graph solver recovers planted placements from noisy pairs with outliers."""

import numpy as np
import pytest

from groundmap.methods.mosaic._pose_graph import solve_placements

COLUMNS, STOPS = 9, 17
COLUMN_STEP, STOP_STEP = 224.0, 112.0  # the thesis plan in map pixels at 1.25 mm/px


def _grid_truth(rng, yaw_deg=0.0):
    k = np.arange(COLUMNS * STOPS)
    col, stop = np.divmod(k, STOPS)
    truth = np.column_stack([col * COLUMN_STEP, stop * STOP_STEP, np.zeros(len(k))])
    truth[:, :2] += rng.uniform(-6, 6, (len(k), 2))      # the robot missed its stops
    truth[:, 2] = np.radians(rng.uniform(-yaw_deg, yaw_deg, len(k)))
    return truth


def _neighbour_pairs():
    """Along columns, across columns and both diagonals, as (i, j)."""
    out = []
    for col in range(COLUMNS):
        for stop in range(STOPS):
            i = col * STOPS + stop
            for dc, ds in ((0, 1), (1, 0), (1, 1), (1, -1)):
                c2, s2 = col + dc, stop + ds
                if c2 < COLUMNS and 0 <= s2 < STOPS:
                    out.append((i, c2 * STOPS + s2))
    return np.array(out)


def _measure(truth, ij, rng, *, noise=0.3, outlier_rate=0.05, rotation=False):
    i, j = ij[:, 0], ij[:, 1]
    offset = truth[j, :2] - truth[i, :2]
    if rotation:  # offsets are measured in the pair's mean frame axes
        mean_yaw = 0.5 * (truth[i, 2] + truth[j, 2])
        c, s = np.cos(-mean_yaw), np.sin(-mean_yaw)
        offset = np.column_stack([c * offset[:, 0] - s * offset[:, 1], s * offset[:, 0] + c * offset[:, 1]])
    measured = offset + rng.normal(0, noise, offset.shape)
    bad = rng.random(len(ij)) < outlier_rate
    angle = rng.uniform(0, 2 * np.pi, bad.sum())
    measured[bad] += rng.uniform(20, 60, bad.sum())[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    return measured, bad


def _rms_after_common_shift(est, truth):
    d = est[:, :2] - truth[:, :2]
    d -= d.mean(axis=0)
    return float(np.sqrt((d ** 2).sum(axis=1).mean()))


@pytest.mark.parametrize("loss", ["huber", "cauchy"])
def test_recovers_grid_with_outliers(loss):
    rng = np.random.default_rng(5)
    truth = _grid_truth(rng)
    ij = _neighbour_pairs()
    measured, bad = _measure(truth, ij, rng)
    assert bad.sum() >= 10
    prior = truth[:, :2] + rng.uniform(-4, 4, (len(truth), 2))
    pairs = np.column_stack([ij, measured, np.ones(len(ij))])
    result = solve_placements(len(truth), pairs, prior=prior, loss=loss)
    assert _rms_after_common_shift(result.placements, truth) < 0.5
    np.testing.assert_array_equal(~result.inliers, bad)
    assert result.report["outlier_pairs"] == bad.sum()
    assert result.report["components"] == 1
    assert np.all(result.residual_norms[bad] > 15)


def test_chained_pairs_alone_drift_but_the_graph_does_not():
    """Control: the same noise along a chain (no redundancy) accumulates."""
    rng = np.random.default_rng(11)
    truth = _grid_truth(rng)
    ij = _neighbour_pairs()
    measured, _ = _measure(truth, ij, rng, noise=0.5, outlier_rate=0.0)
    pairs = np.column_stack([ij, measured, np.ones(len(ij))])
    chain = [(i, j) for i, j in ij if j - i == 1 or (j - i == STOPS and i % STOPS == 0)]
    chain_rows = np.array([k for k, (i, j) in enumerate(ij) if (i, j) in set(chain)])
    prior = truth[:, :2] + rng.uniform(-4, 4, (len(truth), 2))
    chained = solve_placements(len(truth), pairs[chain_rows], prior=prior)
    full = solve_placements(len(truth), pairs, prior=prior)
    assert _rms_after_common_shift(full.placements, truth) < 0.5 * _rms_after_common_shift(chained.placements, truth)


def test_weak_prior_places_a_disconnected_frame_and_fixes_the_gauge():
    rng = np.random.default_rng(2)
    truth = _grid_truth(rng)
    ij = _neighbour_pairs()
    keep = ~np.isin(ij, [0]).any(axis=1)            # frame 0 has no pair at all
    measured, _ = _measure(truth, ij, rng, outlier_rate=0.0)
    pairs = np.column_stack([ij, measured, np.ones(len(ij))])[keep]
    prior = truth[:, :2] + rng.uniform(-4, 4, (len(truth), 2))
    result = solve_placements(len(truth), pairs, prior=prior)
    assert result.report["frames_without_inlier_pair"] == [0]
    assert result.report["components"] == 2
    np.testing.assert_allclose(result.placements[0, :2], prior[0], atol=1e-6)
    # the connected part sits where the prior says on average (gauge), to well under a pixel
    shift = (result.placements[1:, :2] - truth[1:, :2]).mean(axis=0)
    np.testing.assert_allclose(shift, (prior[1:] - truth[1:, :2]).mean(axis=0), atol=0.3)


def test_without_prior_the_solution_is_centred():
    rng = np.random.default_rng(3)
    truth = _grid_truth(rng)
    ij = _neighbour_pairs()
    measured, _ = _measure(truth, ij, rng, outlier_rate=0.0)
    result = solve_placements(len(truth), np.column_stack([ij, measured, np.ones(len(ij))]))
    np.testing.assert_allclose(result.placements[:, :2].mean(axis=0), 0.0, atol=1e-6)
    assert _rms_after_common_shift(result.placements, truth) < 0.5


@pytest.mark.parametrize("measure_yaw", [True, False])
def test_rotation_recovers_planted_yaws(measure_yaw):
    rng = np.random.default_rng(7)
    truth = _grid_truth(rng, yaw_deg=1.5)
    ij = _neighbour_pairs()
    measured, bad = _measure(truth, ij, rng, rotation=True)
    dtheta = truth[ij[:, 1], 2] - truth[ij[:, 0], 2] + np.radians(rng.normal(0, 0.05, len(ij)))
    if not measure_yaw:
        dtheta[:] = np.nan  # yaws must then come from how the offsets turn
    prior = np.column_stack([truth[:, :2] + rng.uniform(-4, 4, (len(truth), 2)), np.zeros(len(truth))])
    pairs = np.column_stack([ij, measured, dtheta, np.ones(len(ij))])
    result = solve_placements(len(truth), pairs, prior=prior, rotation=True)
    yaw_err = np.degrees(result.placements[:, 2] - truth[:, 2])
    yaw_err -= yaw_err.mean()  # the weak prior fixes the common yaw only loosely
    assert np.sqrt(np.mean(yaw_err ** 2)) < (0.05 if measure_yaw else 0.15)
    np.testing.assert_array_equal(~result.inliers, bad)
    # rotate the estimate about its centroid by the common yaw error before comparing positions
    common = np.radians(np.degrees(result.placements[:, 2] - truth[:, 2]).mean())
    centred = result.placements[:, :2] - result.placements[:, :2].mean(axis=0)
    c, s = np.cos(-common), np.sin(-common)
    aligned = np.column_stack([c * centred[:, 0] - s * centred[:, 1], s * centred[:, 0] + c * centred[:, 1]])
    assert _rms_after_common_shift(aligned, truth) < 0.5


def test_unusable_pairs_are_ignored_and_reported():
    pairs = np.array([[0, 1, 10.0, 0.0, 1.0], [1, 2, 0.0, 5.0, 1.0], [0, 2, 10.0, 5.0, 1.0],
                      [0, 2, np.nan, 5.0, 1.0], [0, 1, 99.0, 0.0, 0.0]])
    result = solve_placements(3, pairs)
    d = result.placements[:, :2] - result.placements[0, :2]
    np.testing.assert_allclose(d, [[0, 0], [10, 0], [10, 5]], atol=1e-3)
    assert np.isnan(result.residuals[3:]).all() and not result.inliers[3:].any()
    assert result.report["usable_pairs"] == 3


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="indices"):
        solve_placements(2, [[0, 2, 1.0, 1.0, 1.0]])
    with pytest.raises(ValueError, match="different"):
        solve_placements(2, [[1, 1, 1.0, 1.0, 1.0]])
    with pytest.raises(ValueError, match="loss"):
        solve_placements(2, [[0, 1, 1.0, 1.0, 1.0]], loss="l1")
    with pytest.raises(ValueError, match="shape"):
        solve_placements(2, [[0, 1, 1.0]])
