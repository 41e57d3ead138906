"""The global mosaic recovers planted frame positions better than a chain, despite a bad pair."""

import dataclasses

import cv2
import numpy as np
import pytest

from groundmap.errors import UserError
from groundmap.methods.core._features import i20_ratio, to_gray
from groundmap.methods.mosaic._options import MosaicRun
from groundmap.methods.mosaic._pair_graph import save_pair_graph
from groundmap.methods.mosaic._pair_registration import register_pair
from groundmap.methods.mosaic._pipeline import mosaic_global
from groundmap.methods.mosaic._pose_graph import solve_placements
from support.surveys import GRID_H, GRID_PLAN, GRID_W, grid_survey

H, W = GRID_H, GRID_W
PLAN = GRID_PLAN
BAD = (6, 7)            # this pair's registration is planted wrong
BAD_ERROR = (5.0, -4.0)


def _error(placements, truth):
    d = placements[:, :2] - truth
    d -= d.mean(axis=0)
    return np.hypot(d[:, 0], d[:, 1])


@pytest.fixture(scope="module")
def built():
    survey, truth = grid_survey()
    # the bad pair's frames told by their features (a frame's features are computed when needed,
    # maybe more than once: equal arrays, not the same object)
    bad = [i20_ratio(to_gray(survey.frames[k].image)) for k in BAD]

    def register(feat_a, feat_b, nominal, search_px, **kw):
        match = register_pair(feat_a, feat_b, nominal, search_px, **kw)
        if np.array_equal(feat_a, bad[0]) and np.array_equal(feat_b, bad[1]):
            return dataclasses.replace(match, dx=match.dx + BAD_ERROR[0], dy=match.dy + BAD_ERROR[1])
        return match

    result = mosaic_global(survey, i20_ratio, options=MosaicRun(null_samples=150), register=register)
    return survey, truth, result


def test_placements_match_truth_and_beat_a_chain(built):
    survey, truth, result = built
    err = _error(result.placements, truth)
    assert err.max() < 1.0
    # the chain of the thesis from the same registrations: stops down each column, columns at stop 0
    rows, index = [], {}
    for r in result.report["pairs"]:
        (ca, sa), (cb, sb) = PLAN.grid_position(r["a"]), PLAN.grid_position(r["b"])
        if (ca == cb and sb == sa + 1) or (sa == sb == 0 and cb == ca + 1):
            rows.append([r["a"], r["b"], r["dx"], r["dy"], 1.0])
    assert [r[:2] for r in rows].count(list(BAD)) == 1 and len(rows) == len(PLAN) - 1
    chained = solve_placements(len(PLAN), rows, inlier_px=1e9).placements
    chained_err = _error(chained, truth)
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * np.sqrt(np.mean(chained_err ** 2))
    assert chained_err.max() > 4.0          # the bad seam shifts the rest of its column


def test_bad_pair_is_an_outlier_and_the_report_is_consistent(built):
    survey, truth, result = built
    report = result.report
    bad = [r for r in report["pairs"] if (r["a"], r["b"]) == BAD][0]
    assert bad["rejected_by"] == "outlier" and bad["residual_px"] > 5
    kinds = {r["kind"] for r in report["pairs"]}
    assert kinds == {"stop", "column", "diagonal"}
    good = [r for r in report["pairs"] if r["accepted"]]
    assert len(good) >= len(report["pairs"]) - 3
    assert all(r["score"] > report["pair_threshold"]["threshold"] for r in good)
    assert report["pair_threshold"]["samples"] == 150
    assert report["pair_threshold"]["null_max"] < min(r["score"] for r in good)
    c = report["consistency"]
    assert c["vs_true_poses"]["rms_px"] < 0.6
    # the recorded poses are the plan's, off by the planted ±5 px
    assert 1.5 < c["vs_survey_poses"]["rms_px"] < 6.0
    assert c["rms_residual_px"] < 0.5
    assert result.features.dtype == np.complex64 and result.gray.dtype == np.uint8
    assert result.gray.shape == result.features.shape
    assert result.gray.shape[0] >= 4 * 56 + H and result.gray.shape[1] >= 2 * 112 + W


def test_feathered_gray_mosaic_shows_the_floor_where_frames_overlap(built):
    survey, truth, result = built
    # frame 7's pixels reappear in the mosaic at its solved placement
    x, y = result.placements[7, :2]
    m = np.array([[1.0, 0.0, x - (W - 1) / 2], [0.0, 1.0, y - (H - 1) / 2]])
    back = cv2.warpAffine(result.gray.astype(np.float32), m, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    frame = survey.frames[7].image.astype(np.float32)
    inner = (slice(10, -10), slice(10, -10))
    assert np.corrcoef(back[inner].ravel(), frame[inner].ravel())[0, 1] > 0.95


def test_pair_graph_picture(built, tmp_path):
    _, _, result = built
    path = tmp_path / "graph.png"
    save_pair_graph(result.report, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(UserError, match="global"):
        save_pair_graph({"strategy": "sequential"}, path)


def test_too_small_a_survey_cannot_be_calibrated():
    survey, _ = grid_survey(seed=1)
    with pytest.raises(UserError, match="too small to calibrate"):
        mosaic_global(survey, i20_ratio, options=MosaicRun(null_samples=20))
