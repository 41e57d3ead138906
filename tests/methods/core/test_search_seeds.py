"""MapSearcher's faster global search: the candidate level, batched boxes, climbing — same answers."""

import gc
import tracemalloc

import cv2
import numpy as np
import pytest

from groundmap.methods.core import _search as search
from groundmap.methods.core._features import log_enhance
from groundmap.methods.core._levels import Query
from groundmap.methods.core._peaks import find_peak
from groundmap.methods.core._pyramid import shift_robustness
from groundmap.methods.core._scores import schwartz_scores
from groundmap.methods.core._search import MIN_SHIFT_ROBUSTNESS, MapSearcher
from support.textures import smooth_noise

MAP_SHAPE = (480, 600)


def _gray(shape, seed, sigma=1.5):
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(shape).astype(np.float32)
    return cv2.GaussianBlur(noise, (0, 0), sigma) * 40 + cv2.GaussianBlur(noise, (0, 0), 6) * 150 + 128


@pytest.fixture(scope="module")
def ratio_map():
    image = smooth_noise(MAP_SHAPE, 1, sigma=5.0, complex_=True)
    return image, MapSearcher(image, levels=2)


def _query(image, x, y, h, w, seed):
    """A crop of the features at top-left (x, y), scaled and with a little noise, as a query's."""
    rng = np.random.default_rng(seed)
    noise = rng.normal(0, 0.02, (h, w, 2)).astype(np.float32)
    return (1.7 * image[y:y + h, x:x + w] + noise[..., 0] + 1j * noise[..., 1]).astype(np.complex64)


# Places inside, and at each corner, so that boxes and windows meet the map's border.
PLACES = [(211, 137), (0, 0), (600 - 160, 480 - 120), (0, 480 - 120), (600 - 160, 0)]


@pytest.mark.parametrize("x, y", PLACES)
def test_the_candidate_level_answers_as_the_exhaustive_search(ratio_map, monkeypatch, x, y):
    gray, searcher = ratio_map
    assert searcher._seed_level is not None and searcher._climbable
    template = _query(gray, x, y, 120, 160, seed=x + y)

    def not_needed(*args, **kwargs):
        raise AssertionError("the candidate level should have decided")

    exhaustive = searcher.locate(template, coarse=False)
    assert (exhaustive.ix, exhaustive.iy) == (x, y)
    monkeypatch.setattr(search, "level_seeds", not_needed)
    peak = searcher.locate(template)
    assert (peak.ix, peak.iy) == (x, y)
    assert (peak.x, peak.y, peak.score) == pytest.approx((exhaustive.x, exhaustive.y, exhaustive.score), abs=1e-4)
    assert peak.second <= exhaustive.second + 1e-6


@pytest.mark.parametrize("climb", [True, False], ids=["climb", "boxes"])
@pytest.mark.parametrize("x, y", PLACES)
def test_climbing_and_boxes_refine_to_the_exhaustive_answer(ratio_map, monkeypatch, climb, x, y):
    gray, searcher = ratio_map
    monkeypatch.setattr(searcher, "_climbable", climb)
    template = _query(gray, x, y, 80, 112, seed=3 * x + y)
    exhaustive = searcher.locate(template, coarse=False)
    peak = searcher.locate(template)
    assert (peak.ix, peak.iy) == (exhaustive.ix, exhaustive.iy) == (x, y)
    assert (peak.x, peak.y) == pytest.approx((exhaustive.x, exhaustive.y), abs=1e-3)


@pytest.fixture(scope="module")
def periodic():
    """A floor repeating every 64 px: every period matches a crop equally well."""
    return np.tile(smooth_noise((64, 64), 2, sigma=2.0, complex_=True), (8, 10))


def test_the_candidate_level_is_kept_only_if_it_finds_its_own_crops(periodic):
    assert MapSearcher(smooth_noise((720, 880), 4, sigma=5.0, complex_=True), levels=2)._seed_level is not None
    # Each crop of the periodic floor has 80 equal places: not among the candidate level's best few.
    assert MapSearcher(periodic, levels=2)._seed_level is None


def test_an_undecided_candidate_level_hands_the_search_to_the_coarse_level(periodic, monkeypatch):
    monkeypatch.setattr(search, "ranks_its_crops", lambda *args: True)   # keep the candidate level
    searcher = MapSearcher(periodic, levels=2)
    assert searcher._seed_level is not None
    called = []
    original = search.level_seeds

    def spy(*args, **kwargs):
        called.append(True)
        return original(*args, **kwargs)

    monkeypatch.setattr(search, "level_seeds", spy)
    peak = searcher.locate(periodic[70:190, 30:190])
    # More equal peaks than it verifies: any could win, so the coarse level searches.
    assert called
    assert peak.score == pytest.approx(1.0, abs=1e-4)
    assert (peak.ix - 30) % 64 == 0 and (peak.iy - 70) % 64 == 0


def test_shift_robustness_tells_smooth_from_sharp_features():
    gray = _gray((360, 440), 5, sigma=1.0)
    smooth = smooth_noise((360, 440), 5, sigma=5.0, complex_=True)
    assert shift_robustness(log_enhance(gray), 1) < 0.5 < MIN_SHIFT_ROBUSTNESS <= shift_robustness(smooth, 2)
    assert not MapSearcher(log_enhance(gray), levels=1)._climbable
    # A large constant part (gray values) makes every placement score high; that is not smoothness.
    assert shift_robustness(_gray((360, 440), 5, sigma=1.0), 2) < MIN_SHIFT_ROBUSTNESS


@pytest.mark.parametrize("complex_", [False, True])
def test_point_scores_are_the_schwartz_scores_at_those_places(complex_):
    image = smooth_noise((120, 150), 6, sigma=5.0, complex_=True) if complex_ else _gray((120, 150), 6)
    template = image[30:70, 40:100] * 2 + 0.1
    searcher = MapSearcher(image, levels=0)
    places = np.array([(30, 40), (0, 0), (80, 90), (12, 7)])
    expected = schwartz_scores(image, template)[places[:, 0], places[:, 1]]
    query = Query(searcher._template(template))
    np.testing.assert_allclose(searcher._full.point_scores(query, places), expected, atol=1e-5)


def test_locating_does_not_hold_on_to_spectra():
    """A search's spectra are freed when it returns, without waiting for the garbage collector."""
    image = smooth_noise((400, 500), 7, sigma=5.0, complex_=True)
    searcher = MapSearcher(image, levels=2)
    template = image[100:220, 150:310]
    searcher.locate(template, coarse=False)   # the map's own spectrum, cached once
    was_enabled = gc.isenabled()
    gc.disable()
    tracemalloc.start()
    try:
        searcher.locate(template, coarse=False)
        first = tracemalloc.get_traced_memory()[0]
        for _ in range(5):
            searcher.locate(template, coarse=False)
            searcher.locate(template)
        grown = tracemalloc.get_traced_memory()[0] - first
    finally:
        tracemalloc.stop()
        if was_enabled:
            gc.enable()
    spectrum_bytes = np.prod(searcher._full.fft_shape) * 8
    assert grown < spectrum_bytes / 2


def test_small_templates_skip_the_candidate_level(ratio_map, monkeypatch):
    gray, searcher = ratio_map
    template = _query(gray, 301, 222, 60, 120, seed=9)   # 60 rows: under 8 px once reduced thrice
    called = []
    original = search.level_seeds

    def spy(*args, **kwargs):
        called.append(True)
        return original(*args, **kwargs)

    monkeypatch.setattr(search, "level_seeds", spy)
    peak = searcher.locate(template)
    assert called and (peak.ix, peak.iy) == (301, 222)
    assert search.MIN_COARSE_SIDE * 2 ** (searcher.levels + 1) > 60


def test_exhaustive_peak_of_planted_crop_matches_find_peak(ratio_map):
    gray, searcher = ratio_map
    template = _query(gray, 77, 301, 120, 160, seed=11)
    expected = find_peak(schwartz_scores(searcher.image, template))
    peak = searcher.locate(template, coarse=False)
    assert (peak.ix, peak.iy, peak.second) == (expected.ix, expected.iy, pytest.approx(expected.second, abs=1e-5))


def test_one_opencv_thread_restores_the_thread_count():
    from groundmap._parallel import one_opencv_thread

    before = cv2.getNumThreads()
    with pytest.raises(RuntimeError):
        with one_opencv_thread():
            assert cv2.getNumThreads() == 1
            raise RuntimeError("the count comes back even on an error")
    assert cv2.getNumThreads() == before
