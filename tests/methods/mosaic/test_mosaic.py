"""Sequential mosaicing and pair registration recover planted frame positions."""

import numpy as np
import pytest

from groundmap.datasets import Session, SurveyPlan, UserError
from groundmap.methods.core._features import i20_ratio, normalize_gray
from groundmap.methods.mosaic._options import MosaicRun
from groundmap.methods.mosaic._pair_registration import register_pair
from groundmap.methods.mosaic._sequential import frames_in_use, mosaic_sequential
from support.surveys import make_survey, make_texture


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=3, stops=5, error_px=3, seed=0)


def _relative_errors(result, survey):
    """Placement minus truth of every used frame, both relative to frame 0 (px)."""
    used = ~np.isnan(result.placements[:, 0])
    truth = survey.true_centres()
    return (result.placements[used, :2] - result.placements[0, :2]) - (truth[used] - truth[0])


def _zero_mean(gray):
    return normalize_gray(gray, mean=0.0, std=1.0)


@pytest.mark.parametrize("features, every_other, score, tolerance", [
    (normalize_gray, False, "schwartz", 1.0),   # gray17
    (normalize_gray, True, "schwartz", 1.0),    # gray9: 16 px seams
    (i20_ratio, False, "schwartz", 1.0),        # i20_ratio
    (i20_ratio, True, "schwartz", 2.0),         # frame-border effects of I20 fill half a 16 px seam
    (_zero_mean, False, "phase", 1.0),          # phase_corr
    (_zero_mean, True, "phase", 2.0),
])
def test_mosaic_places_frames_at_planted_positions(survey, features, every_other, score, tolerance):
    result = mosaic_sequential(survey.session, features, options=MosaicRun(every_other=every_other, score=score))
    errors = _relative_errors(result, survey)
    assert np.abs(errors).max() <= tolerance
    assert result.placements.shape == (15, 3)
    assert np.all(result.placements[~np.isnan(result.placements[:, 0]), 2] == 0.0)


def test_nine_boundaries_leave_odd_stops_out(survey):
    result = mosaic_sequential(survey.session, normalize_gray, options=MosaicRun(every_other=True))
    placed = ~np.isnan(result.placements[:, 0])
    assert placed.tolist() == [stop % 2 == 0 for col in range(3) for stop in range(5)]
    assert len(result.report["stops"]) == 3 * 2 and len(result.report["columns"]) == 2
    assert [(p["a"], p["b"]) for p in result.report["stops"][:2]] == [(0, 2), (2, 4)]


def test_mosaic_juxtaposes_frames_unresampled(survey):
    """Every map pixel is a pixel of one survey frame, at its placement (no blending)."""
    result = mosaic_sequential(survey.session, normalize_gray)
    h, w = survey.session.frames[0].image.shape
    x, y = result.placements[14, :2] - ((w - 1) / 2, (h - 1) / 2)
    assert x == int(x) and y == int(y)
    # The last frame was painted last, so its whole footprint is its own pixels.
    np.testing.assert_array_equal(result.gray[int(y):int(y) + h, int(x):int(x) + w],
                                  survey.session.frames[14].image)
    assert result.gray.dtype == np.uint8 and result.features.shape == result.gray.shape
    assert result.features.dtype == np.float32


def test_mosaic_report_lists_every_pair(survey):
    result = mosaic_sequential(survey.session, normalize_gray)
    report = result.report
    assert len(report["stops"]) == 3 * 4 and len(report["columns"]) == 2
    assert all(p["score"] > 0.99 for p in report["stops"] + report["columns"])
    assert report["unmatched"] == 0 and report["at_edge"] == 0
    pair = report["stops"][0]
    truth = survey.tops[pair["b"]] - survey.tops[pair["a"]]
    assert (pair["dx"], pair["dy"]) == pytest.approx(tuple(truth), abs=0.1)


def test_frames_in_use():
    plan = SurveyPlan(columns=2, stops=17)
    assert frames_in_use(plan, False)[1] == list(range(17, 34))
    assert frames_in_use(plan, True)[0] == list(range(0, 17, 2)) and len(frames_in_use(plan, True)[0]) == 9


def test_mosaic_refuses_survey_without_scale_or_matching_plan(survey):
    no_scale = Session(survey.session.frames, mm_per_px=None, meta=survey.session.meta)
    with pytest.raises(UserError, match="mm_per_px"):
        mosaic_sequential(no_scale, normalize_gray)
    short = Session(survey.session.frames[:14], mm_per_px=1.25, meta=survey.session.meta)
    with pytest.raises(UserError, match="plan"):
        mosaic_sequential(short, normalize_gray)


# ---------------------------------------------------------------- register_pair

@pytest.fixture(scope="module")
def texture():
    return make_texture((400, 500), seed=3).astype(np.float32)


@pytest.mark.parametrize("score", ["schwartz", "phase"])
@pytest.mark.parametrize("true_offset", [(0, 112), (5, 118), (-7, 100), (224, -3)])
def test_register_pair_recovers_planted_offset(texture, score, true_offset):
    dx, dy = true_offset
    a = texture[20:260, 100:420]
    b = texture[20 + dy:260 + dy, 100 + dx:420 + dx]
    nominal = (224, 0) if abs(dx) > 100 else (0, 112)
    match = register_pair(a, b, nominal, 16, score=score)
    assert (match.dx, match.dy) == pytest.approx((dx, dy), abs=0.1)
    assert not match.at_edge and match.score > match.second


def test_register_pair_small_seam_and_complex_features(texture):
    a = i20_ratio(texture[0:160, 0:320])
    wide = register_pair(a, i20_ratio(texture[70:230, 3:323]), (0, 64), 16)
    assert (wide.dx, wide.dy) == pytest.approx((3, 70), abs=0.25)
    # A 10 px seam is all frame border for I20 (its filters reach 8 px): still within a pixel.
    narrow = register_pair(a, i20_ratio(texture[150:310, 3:323]), (0, 144), 16)
    assert (narrow.dx, narrow.dy) == pytest.approx((3, 150), abs=1.0)


def test_register_pair_flags_offsets_beyond_the_search(texture):
    a, b = texture[0:240, 0:320], texture[130:370, 0:320]
    match = register_pair(a, b, (0, 112), 8)
    assert match.at_edge and match.dy == pytest.approx(120, abs=0.5)


def test_register_pair_uses_masks(texture):
    """Uncovered pixels (mask 0) do not count, even when they hold strong false texture."""
    a, b = texture[0:240, 0:320].copy(), texture[110:350, 4:324].copy()
    a_mask = np.ones(a.shape, bool)
    a_mask[:, 280:] = False
    a[:, 280:] = 1000.0 * np.sin(np.arange(40))
    match = register_pair(a, b, (0, 112), 16, mask_a=a_mask)
    assert (match.dx, match.dy) == pytest.approx((4, 110), abs=0.1)


def test_register_pair_featureless_and_disjoint():
    flat = np.zeros((240, 320), np.float32)
    match = register_pair(flat, flat, (0, 112), 16)
    assert (match.dx, match.dy, match.score) == (0.0, 112.0, 0.0)
    with pytest.raises(UserError, match="do not overlap"):
        register_pair(flat, flat, (0, 300), 16)
    with pytest.raises(UserError, match="score"):
        register_pair(flat, flat, (0, 112), 16, score="ncc")
