"""MapSearcher: the same answers as the exhaustive Schwartz search, coarse-to-fine and windowed."""

import pickle

import numpy as np
import pytest

from groundmap.datasets import UserError
from groundmap.methods.core._features import i20_ratio, log_enhance, normalize_gray
from groundmap.methods.core._peaks import Peak, find_peak
from groundmap.methods.core._pyramid import phase_robustness, reduce
from groundmap.methods.core._scores import schwartz_scores
from groundmap.methods.core._search import EXHAUSTIVE_PLACEMENTS, MapSearcher
from support.textures import smooth_noise

CROPS = [(60, 120), (120, 160), (200, 300)]
MAP_SHAPE = (420, 520)


@pytest.fixture(scope="module", params=[False, True], ids=["real", "complex"])
def planted(request):
    """A map, its searcher, and crops cut at known places (one per crop size)."""
    image = smooth_noise(MAP_SHAPE, 1, complex_=request.param)
    rng = np.random.default_rng(2)
    crops = []
    for h, w in CROPS:
        y, x = int(rng.integers(0, MAP_SHAPE[0] - h)), int(rng.integers(0, MAP_SHAPE[1] - w))
        noise = smooth_noise((h, w), 3, complex_=request.param, sigma=0.7) * 0.05
        crops.append(((x, y), 1.7 * image[y:y + h, x:x + w] + noise))
    searcher = MapSearcher(image)
    assert searcher.levels == 2      # so the default locate really goes coarse-to-fine
    return image, searcher, crops


def _same_peak(a: Peak, b: Peak, *, second=True):
    assert (a.ix, a.iy) == (b.ix, b.iy)
    assert a.x == pytest.approx(b.x, abs=1e-3) and a.y == pytest.approx(b.y, abs=1e-3)
    assert a.score == pytest.approx(b.score, abs=1e-5)
    if second:
        assert a.second == pytest.approx(b.second, abs=1e-5)


def test_scores_equal_schwartz_scores(planted):
    image, searcher, crops = planted
    for _, template in crops:
        np.testing.assert_allclose(searcher.scores(template), schwartz_scores(image, template), atol=1e-5)


@pytest.mark.parametrize("crop", range(len(CROPS)), ids=[f"{h}x{w}" for h, w in CROPS])
def test_locate_agrees_with_exhaustive_search(planted, crop):
    image, searcher, crops = planted
    (x, y), template = crops[crop]
    exhaustive = find_peak(schwartz_scores(image, template))
    assert (exhaustive.ix, exhaustive.iy) == (x, y)
    _same_peak(searcher.locate(template, coarse=False), exhaustive)
    coarse = searcher.locate(template)
    _same_peak(coarse, exhaustive, second=False)
    assert coarse.second <= exhaustive.second + 1e-6      # documented lower bound
    whole = searcher.locate(template, window=(0, 0, 10_000, 10_000))
    _same_peak(whole, coarse, second=False)


@pytest.mark.parametrize("crop", range(len(CROPS)), ids=[f"{h}x{w}" for h, w in CROPS])
def test_windowed_locate_agrees_with_window_of_exhaustive_scores(planted, crop):
    image, searcher, crops = planted
    (x, y), template = crops[crop]
    full = schwartz_scores(image, template)
    for radius, (cx, cy) in [(20, (x + 7, y - 5)), (3, (x, y)), (90, (x - 30, y + 40))]:
        window = (cx - radius, cy - radius, cx + radius, cy + radius)
        peak = searcher.locate(template, window=window)
        assert (peak.ix, peak.iy) == (x, y)
        x0, y0 = max(window[0], 0), max(window[1], 0)
        block = full[y0:window[3] + 1, x0:window[2] + 1]
        expected = find_peak(block)
        assert peak.score == pytest.approx(expected.score, abs=1e-5)
        if (2 * radius + 1) ** 2 <= EXHAUSTIVE_PLACEMENTS:   # searched exhaustively: the same second
            assert peak.second == pytest.approx(expected.second, abs=1e-5)
        else:   # coarse-to-fine: the refined runner-up, a lower bound of the window's second
            assert 0.0 < peak.second <= expected.second + 1e-6


def test_window_scores_match_and_are_zero_outside_the_map(planted):
    image, searcher, crops = planted
    _, template = crops[1]
    full = schwartz_scores(image, template)
    rows, cols = full.shape
    block = searcher.scores(template, window=(cols - 10, -4, cols + 5, 12))
    assert block.shape == (17, 16)
    np.testing.assert_allclose(block[4:, :10], full[:13, cols - 10:], atol=1e-5)
    assert (block[:4] == 0).all() and (block[:, 10:] == 0).all()


def test_window_away_from_the_truth_finds_the_best_inside_it(planted):
    image, searcher, crops = planted
    (x, y), template = crops[0]
    window = (x + 40, y + 30, x + 60, y + 50)
    peak = searcher.locate(template, window=window)
    assert window[0] <= peak.ix <= window[2] and window[1] <= peak.iy <= window[3]
    assert peak.score < 0.9


def test_window_outside_the_map_scores_zero(planted):
    _, searcher, crops = planted
    assert searcher.locate(crops[0][1], window=(5000, 5000, 5100, 5100)) == Peak.none()


def test_duplicated_place_gives_a_second_peak_as_good_as_the_first():
    image = smooth_noise(MAP_SHAPE, 4)
    image[250:370, 300:460] = image[20:140, 30:190]
    template = image[20:140, 30:190]
    peak = MapSearcher(image).locate(template)
    assert {(peak.ix, peak.iy)} <= {(30, 20), (300, 250)}
    assert peak.score == pytest.approx(1.0, abs=1e-5)
    assert peak.second == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("feature", [normalize_gray, log_enhance, i20_ratio])
@pytest.mark.parametrize("levels", [1, 2])
def test_coarse_to_fine_agrees_on_thesis_features(feature, levels):
    """Features of a separately processed, re-lit crop: coarse-to-fine finds the exhaustive answer."""
    gray = smooth_noise((360, 440), 5, sigma=1.5) * 40 + 128
    searcher = MapSearcher(feature(gray), levels=levels)
    rng = np.random.default_rng(6)
    for _ in range(3):
        y, x = int(rng.integers(0, 360 - 120)), int(rng.integers(0, 440 - 160))
        crop = gray[y:y + 120, x:x + 160] * 1.1 + 5 + rng.normal(0, 2, (120, 160)).astype(np.float32)
        template = feature(crop)
        coarse, exhaustive = searcher.locate(template), searcher.locate(template, coarse=False)
        assert (exhaustive.ix, exhaustive.iy) == (x, y)
        _same_peak(coarse, exhaustive, second=False)


def test_automatic_levels_follow_the_smoothness_of_the_features():
    gray = smooth_noise((360, 440), 12, sigma=1.0) * 40 + 128
    sharp, smooth = log_enhance(gray), i20_ratio(gray)
    assert phase_robustness(sharp, 2) < 0.6 < 0.8 < phase_robustness(smooth, 2)
    assert MapSearcher(sharp).levels == 0           # LoG: the coarse image depends on the sampling phase
    assert MapSearcher(smooth).levels == 2
    assert MapSearcher(normalize_gray(gray)).levels == 2
    assert MapSearcher(sharp, levels=1).levels == 1  # an explicit choice is kept


def test_sharp_features_are_still_located_by_default():
    gray = smooth_noise((360, 440), 13, sigma=0.7) * 40 + 128
    searcher = MapSearcher(log_enhance(gray))
    rng = np.random.default_rng(14)
    for _ in range(3):
        y, x = int(rng.integers(0, 240)), int(rng.integers(0, 280))
        crop = gray[y:y + 120, x:x + 160] + rng.normal(0, 2, (120, 160)).astype(np.float32)
        peak = searcher.locate(log_enhance(crop))
        assert (peak.ix, peak.iy) == (x, y)


def test_reduce_keeps_placements_aligned():
    image = smooth_noise((256, 320), 7, complex_=True)
    small = reduce(image, 2)
    assert small.shape == (64, 80) and small.dtype == np.complex64
    # a crop at a multiple of 4 reduces to the same coarse pixels, away from the crop's reflected border
    np.testing.assert_allclose(reduce(image[40:120, 64:160], 2)[2:-2, 2:-2], small[12:28, 18:38], atol=1e-5)


def test_searcher_pickles_without_its_caches():
    image = smooth_noise(MAP_SHAPE, 8, complex_=True)
    searcher = MapSearcher(image, levels=1)
    template = image[100:160, 200:320]
    before = searcher.locate(template, coarse=False)
    data = pickle.dumps(searcher)
    assert len(data) < image.nbytes * 1.05
    clone = pickle.loads(data)
    assert clone.levels == 1
    assert pickle.loads(pickle.dumps(MapSearcher(image))).levels == MapSearcher(image).levels == 2
    _same_peak(clone.locate(template, coarse=False), before)


def test_zero_energy_template_scores_zero_not_nan(planted):
    image, searcher, _ = planted
    template = np.zeros((40, 50), image.dtype)
    assert searcher.locate(template) == Peak.none()
    assert (searcher.scores(template) == 0).all()


def test_constant_query_features_score_zero():
    gray = smooth_noise((200, 240), 9) * 40 + 128
    peak = MapSearcher(i20_ratio(gray)).locate(i20_ratio(np.full((60, 80), 90.0, np.float32)))
    assert peak.score == 0.0


@pytest.mark.parametrize("template, message", [
    (np.zeros((500, 10), np.float32), "larger than the map"),
    (np.ones((10, 10), bool), "template: unsupported dtype bool"),
    (np.zeros((0, 10), np.float32), "template: image is empty"),
    (np.full((10, 10), np.inf, np.float32), "NaN or inf"),
    (np.ones((10, 10), np.complex64), "complex template but the map is real"),
])
def test_locate_refuses_bad_templates(template, message):
    searcher = MapSearcher(smooth_noise((100, 120), 10))
    with pytest.raises(UserError, match=message):
        searcher.locate(template)


@pytest.mark.parametrize("kwargs, message", [
    ({"window": (0, 0, 5)}, "four numbers"),
    ({"window": (10, 0, 5, 5)}, "x0 ≤ x1"),
    ({"window": (0, float("nan"), 5, 5)}, "finite"),
    ({"candidates": 0}, "candidates"),
    ({"exclusion_px": -2}, "exclusion_px"),
])
def test_locate_refuses_bad_options(kwargs, message):
    searcher = MapSearcher(smooth_noise((100, 120), 10))
    with pytest.raises(UserError, match=message):
        searcher.locate(smooth_noise((20, 20), 11), **kwargs)


@pytest.mark.parametrize("image, kwargs, message", [
    (np.zeros((50, 60), np.float32), {}, "zero everywhere"),
    (np.full((50, 60), np.nan, np.float32), {}, "NaN"),
    (np.ones((50, 60), np.float32), {"levels": 5}, "levels"),
    (np.ones((50, 60), np.float32), {"levels": 1.5}, "levels"),
])
def test_searcher_refuses_bad_maps(image, kwargs, message):
    with pytest.raises(UserError, match=message):
        MapSearcher(image, **kwargs)


@pytest.mark.parametrize("coarse", [True, False])
def test_excluded_placements_give_the_best_false_place(planted, coarse):
    """With the true place excluded (a null sample) the search answers the best placement whose
    window does not overlap the truth, as the exhaustive surface with that place blanked out does."""
    from groundmap.methods.locate._robust import overlapping_placements

    image, searcher, crops = planted
    for (x, y), template in crops:
        h, w = template.shape
        exclude = overlapping_placements((x + (w - 1) / 2.0, y + (h - 1) / 2.0), template.shape)
        assert exclude == (x - w + 1, y - h + 1, x + w - 1, y + h - 1)
        found = searcher.locate(template, exclude=exclude, coarse=coarse)
        blanked = searcher.scores(template).copy()
        blanked[max(y - h + 1, 0):y + h, max(x - w + 1, 0):x + w] = 0.0
        assert found.score == pytest.approx(float(blanked.max()), abs=2e-3)
        if found.score > 0:   # (the largest crop leaves no placement that does not overlap it)
            assert abs(found.ix - x) >= w or abs(found.iy - y) >= h   # its window does not overlap the truth
        assert found.score < 0.9 < searcher.locate(template).score


def test_climb_reaches_the_peak_of_a_slightly_changed_template(planted):
    """From a placement 2 px off, the climb ends on the exhaustive peak, sub-pixel."""
    image, searcher, crops = planted
    (x, y), template = crops[1]
    start = Peak(float(x + 2), float(y - 1), 0.0, 0.0, x + 2, y - 1)
    found = searcher.climb(template, start)
    assert (found.ix, found.iy) == (x, y)
    exhaustive = searcher.locate(template, coarse=False)
    assert found.x == pytest.approx(exhaustive.x, abs=1e-3) and found.y == pytest.approx(exhaustive.y, abs=1e-3)
    assert found.score == pytest.approx(exhaustive.score, abs=1e-5)
    boxed = searcher.climb(template, start, window=(x + 1, y - 3, x + 5, y + 3))   # the peak lies outside
    assert boxed.ix == x + 1
