"""Speed of the numeric kernels, with cv2.matchTemplate as the baseline.

``make test`` runs these once each with ``--benchmark-disable`` (a quick smoke
test that they still find the planted crop); ``make speed`` times them:

    .venv/bin/pytest -q tests/benchmarks --benchmark-enable

The map is the thesis's size (2112 × 2032 px) of a smooth random texture, its
features are I20/I11 (the default method's), the query a 120×160 crop (and a
whole 240×320 frame, as ``groundmap track`` locates). The kernels: the
orientation tensor and the features of a query, LoG enhancement, the full
score surface, the searcher (build, global coarse-to-fine and exhaustive,
tracking windows), the default method's robust procedure (the yaw from the
phase, the polish, a whole tracking locate and a null sample of its
calibration, on a query turned by 1.5°), the registration of one survey pair
(mosaicing), and the baseline.
"""

import contextlib

import cv2
import numpy as np
import pytest

from groundmap._parallel import one_opencv_thread
from groundmap.bench.speed._crops import TRACKING_RADIUS_PX
from groundmap.methods.core._features import i20_ratio, log_enhance, orientation_tensor
from groundmap.methods.core._peaks import find_peak
from groundmap.methods.core._scores import schwartz_scores
from groundmap.methods.core._search import MapSearcher
from groundmap.methods.locate._robust import Locator
from groundmap.methods.locate._rules import NullRule
from groundmap.methods.locate._yaw import SAMPLE_STRIDE, tensor_yaw, turn_features, warp_view
from groundmap.methods.mosaic._pair_registration import register_pair

MAP_SHAPE = (2112, 2032)
CROP = (120, 160)
FRAME = (240, 320)
TRUTH = (1013, 877)  # top-left (x, y) of the query crop


@pytest.fixture(scope="module")
def floor():
    """Gray map, its I20/I11 feature map, and a query crop's features (built once per module)."""
    rng = np.random.default_rng(0)
    noise = rng.standard_normal(MAP_SHAPE).astype(np.float32)
    gray = cv2.GaussianBlur(noise, (0, 0), 1.5) * 40 + cv2.GaussianBlur(noise, (0, 0), 6) * 200 + 128
    x, y = TRUTH
    crop = gray[y:y + CROP[0], x:x + CROP[1]] + rng.normal(0, 2, CROP).astype(np.float32)
    return gray, i20_ratio(gray), i20_ratio(crop)


@pytest.fixture(scope="module")
def frame(floor):
    """A whole 240×320 camera frame at TRUTH, in gray values (its features are the benchmark's work)."""
    x, y = TRUTH
    noise = np.random.default_rng(3).normal(0, 2, FRAME).astype(np.float32)
    return floor[0][y:y + FRAME[0], x:x + FRAME[1]] + noise


@pytest.fixture(scope="module")
def searcher(floor):
    return MapSearcher(floor[1])


def test_orientation_tensor_frame(benchmark):
    frame = np.random.default_rng(1).uniform(0, 255, FRAME).astype(np.float32)
    i20, i11 = benchmark(orientation_tensor, frame)
    assert i20.shape == i11.shape == FRAME


@pytest.mark.parametrize("size", [CROP, FRAME], ids=["120x160", "240x320"])
def test_i20_ratio_query(benchmark, size):
    query = np.random.default_rng(1).uniform(0, 255, size).astype(np.float32)
    assert benchmark(i20_ratio, query).shape == size


def test_log_enhance_frame(benchmark):
    frame = np.random.default_rng(2).uniform(0, 255, FRAME).astype(np.float32)
    assert benchmark(log_enhance, frame).shape == FRAME


def test_schwartz_scores_full_map(benchmark, floor):
    _, features, query = floor
    peak = find_peak(benchmark(schwartz_scores, features, query))
    assert (peak.ix, peak.iy) == TRUTH


def test_searcher_build(benchmark, floor):
    peak = benchmark(MapSearcher, floor[1]).locate(floor[2])
    assert (peak.ix, peak.iy) == TRUTH


def test_locate_global_coarse_to_fine(benchmark, searcher, floor):
    peak = benchmark(searcher.locate, floor[2])
    assert (peak.ix, peak.iy) == TRUTH


def test_locate_global_exhaustive(benchmark, searcher, floor):
    peak = benchmark(searcher.locate, floor[2], coarse=False)
    assert (peak.ix, peak.iy) == TRUTH


def test_locate_global_frame(benchmark, searcher, frame):
    """What ``groundmap track`` does for a frame it cannot track: features and a global search."""
    peak = benchmark(lambda: searcher.locate(i20_ratio(frame)))
    assert (peak.ix, peak.iy) == TRUTH


@pytest.mark.parametrize("radius", [TRACKING_RADIUS_PX, 48.0], ids=["tracker", "r48"])
def test_locate_tracking_window(benchmark, searcher, floor, radius):
    """The windowed search of a tracked crop, features precomputed; the prior is 3 px off."""
    x, y = TRUTH[0] + 3, TRUTH[1] - 3
    peak = benchmark(searcher.locate, floor[2], window=(x - radius, y - radius, x + radius, y + radius))
    assert (peak.ix, peak.iy) == TRUTH


TURN = np.radians(1.5)


@pytest.fixture(scope="module")
def turned(floor):
    """The 120×160 query of ``floor`` seen by a camera turned by 1.5°: gray values and features."""
    gray = floor[0]
    x, y = TRUTH
    view = warp_view(gray[y - 20:y + CROP[0] + 20, x - 20:x + CROP[1] + 20], TURN)[20:-20, 20:-20]
    return view, i20_ratio(view)


def test_phase_yaw(benchmark, searcher, turned):
    """The robust locate's yaw: one weighted scalar product over every third pixel, no search."""
    place = searcher.locate(turned[1])
    yaw = benchmark(tensor_yaw, turned[1], searcher.image, place, stride=SAMPLE_STRIDE)
    assert abs(np.degrees(yaw - TURN)) < 0.3


def test_polish(benchmark, searcher, turned):
    """The robust locate's polish: the features turned back by the yaw, climbing on five scores."""
    place = searcher.locate(turned[1])

    def polish():
        inner = turn_features(turned[1], TURN, margin=4, stride=SAMPLE_STRIDE)
        return searcher.climb(inner, place.shifted(4, 4), stride=SAMPLE_STRIDE)

    peak = benchmark(polish)
    assert np.hypot(peak.x - 4 - TRUTH[0], peak.y - 4 - TRUTH[1]) < 0.5


@pytest.mark.parametrize("threads", ["opencv-1-thread", "opencv-all-threads"])
def test_robust_tracking_locate(benchmark, searcher, turned, threads):
    """``i20_ratio_global``'s tracking locate, features included: the window search, the yaw, the
    polish; with OpenCV single-threaded (as ``groundmap speed`` and ``track`` run it) or not."""
    x, y = TRUTH[0] + 3, TRUTH[1] - 3
    r = TRACKING_RADIUS_PX
    pool = one_opencv_thread() if threads == "opencv-1-thread" else contextlib.nullcontext()
    with pool:
        found = benchmark(lambda: Locator(searcher, i20_ratio, turned[0], window=(x - r, y - r, x + r, y + r),
                                          rule=NullRule(0.01 / 4), analytic_yaw=True).locate())
    assert np.hypot(found.x_px - TRUTH[0] - (CROP[1] - 1) / 2, found.y_px - TRUTH[1] - (CROP[0] - 1) / 2) < 0.5


def test_null_sample(benchmark, searcher, turned):
    """One null sample of the located threshold: every stage, the true place excluded (the build's cost)."""
    centre = (TRUTH[0] + (CROP[1] - 1) / 2, TRUTH[1] + (CROP[0] - 1) / 2)
    found = benchmark(lambda: Locator(searcher, i20_ratio, turned[0], away_from=centre, analytic_yaw=True).locate())
    assert max(abs(found.x_px - centre[0]) >= CROP[1], abs(found.y_px - centre[1]) >= CROP[0])


def test_register_survey_pair(benchmark, floor):
    """Mosaicing's kernel: two 240×320 frames of a column, 112 px apart, searched ±16 px."""
    x, y = TRUTH
    a = floor[1][y:y + FRAME[0], x:x + FRAME[1]]
    b = floor[1][y + 112:y + 112 + FRAME[0], x + 3:x + 3 + FRAME[1]]
    match = benchmark(register_pair, a, b, (0, 112), 16)
    assert (round(match.dx), round(match.dy)) == (3, 112)


@pytest.mark.parametrize("size", [CROP, FRAME], ids=["120x160", "240x320"])
def test_baseline_match_template_ccorr_normed(benchmark, floor, size):
    gray = floor[0]
    x, y = TRUTH
    template = np.ascontiguousarray(gray[y:y + size[0], x:x + size[1]])
    scores = benchmark(cv2.matchTemplate, gray, template, cv2.TM_CCORR_NORMED)
    assert np.unravel_index(int(np.argmax(scores)), scores.shape) == (y, x)
