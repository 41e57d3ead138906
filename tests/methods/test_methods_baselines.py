"""The fast searches of the two baselines: phase correlation coarse-to-fine, ORB vote and windowed fit."""

import math
import pickle

import cv2
import numpy as np
import pytest

from groundmap import methods
from groundmap.datasets import UserError
from groundmap.methods.core._features import normalize_gray
from groundmap.methods.core._pyramid import reduce
from groundmap.methods.core._scores import phase_correlation_surface
from groundmap.methods.plugins._orb import vote_centres, vote_peaks
from groundmap.methods.plugins._phase_corr import PhaseSearcher
from support.surveys import make_survey, make_texture, texture_to_map

# Top-left corners of planted crops in the texture map, and crop sizes (as the bench's).
PLACES = [(37, 52), (402, 311), (611, 118)]
SIZES = [(60, 120), (120, 160), (200, 300)]


@pytest.fixture(scope="module")
def texture_map():
    return normalize_gray(make_texture((560, 960), seed=3).astype(np.float32), mean=0.0, std=1.0)


def _noisy(crop, seed):
    """The crop as another picture would show it: other gain and offset, sensor noise."""
    rng = np.random.default_rng(seed)
    return (1.1 * crop + 0.2 + rng.normal(0, 0.05, crop.shape)).astype(np.float32)


def test_coarse_surface_is_phase_correlation_of_the_reduced_images(texture_map):
    searcher = PhaseSearcher(texture_map, levels=1)
    template = _noisy(texture_map[300:420, 200:360], 0)
    expected = phase_correlation_surface(reduce(texture_map, 1), reduce(template, 1))
    got = searcher.coarse_surface(template)
    assert got.shape == expected.shape
    np.testing.assert_allclose(got, expected, atol=1e-5 * float(expected.max()))
    assert np.unravel_index(np.argmax(got), got.shape) == (150, 100)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_coarse_to_fine_finds_planted_crops_as_the_full_search_does(texture_map, size):
    h, w = size
    fast, full = PhaseSearcher(texture_map, levels=1), PhaseSearcher(texture_map, levels=0)
    window = (0, 0, texture_map.shape[1] - w, texture_map.shape[0] - h)
    for k, (x, y) in enumerate(PLACES):
        template = _noisy(texture_map[y:y + h, x:x + w], k)
        peak = fast.locate(template, window=window, candidates=8)
        assert abs(peak.x - x) <= 0.5 and abs(peak.y - y) <= 0.5, (size, (x, y), peak)
        reference = full.locate(template, window=window, candidates=8)
        assert (peak.ix, peak.iy) == (reference.ix, reference.iy)
        assert 0.0 <= peak.second < peak.score


def test_searcher_survives_pickling(texture_map):
    searcher = PhaseSearcher(texture_map, levels=1)
    back = pickle.loads(pickle.dumps(searcher))
    template = _noisy(texture_map[100:220, 500:660], 1)
    window = (0, 0, texture_map.shape[1] - 160, texture_map.shape[0] - 120)
    assert back.locate(template, window=window, candidates=8) == searcher.locate(template, window=window, candidates=8)


def test_large_tracking_window_searches_coarse_to_fine_inside_it(texture_map):
    """A 301×301-placement window takes the coarse path; the answer stays inside the window."""
    searcher = PhaseSearcher(texture_map, levels=1)
    x, y, h, w = 402, 311, 120, 160
    template = _noisy(texture_map[y:y + h, x:x + w], 2)
    peak = searcher.locate(template, window=(x - 170, y - 120, x + 130, y + 180), candidates=8)
    assert abs(peak.x - x) <= 0.5 and abs(peak.y - y) <= 0.5
    elsewhere = (x + 40, 0, x + 340, 300)  # excludes the truth
    peak = searcher.locate(template, window=elsewhere, candidates=8)
    assert elsewhere[0] <= peak.x <= elsewhere[2] and elsewhere[1] <= peak.y <= elsewhere[3]


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=3, stops=5, error_px=3, seed=0)


@pytest.fixture(scope="module")
def orb_map(survey):
    return methods.get("orb").build_map(survey.session)


def _rotated_query(survey, centre, yaw, size, seed=0):
    """An h×w picture centred on texture point ``centre``, its axes turned by ``yaw`` from the floor's."""
    h, w = size
    c, s = math.cos(yaw), math.sin(yaw)
    half = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    rotation = np.array([[c, -s], [s, c]])
    to_texture = np.hstack([rotation, (np.asarray(centre) - rotation @ half)[:, None]])
    picture = cv2.warpAffine(survey.texture, to_texture, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    rng = np.random.default_rng(seed)
    return np.clip(np.rint(1.05 * picture + 4 + rng.normal(0, 1.0, picture.shape)), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("yaw_deg", [20.0, -35.0, 90.0])
def test_orb_recovers_a_planted_rotation_and_place(orb_map, survey, yaw_deg):
    centre = (510.0, 380.0)
    query = _rotated_query(survey, centre, math.radians(yaw_deg), (120, 160))
    est = methods.get("orb").locate(orb_map, query)
    truth = np.array(centre) + texture_to_map(orb_map, survey)
    assert est.located
    assert math.hypot(est.x_px - truth[0], est.y_px - truth[1]) <= 2.0
    assert abs(math.degrees(est.yaw) - yaw_deg) <= 1.0



@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -120.0])
def test_each_match_votes_for_the_planted_centre(yaw_deg):
    """Query keypoints turned by the yaw and shifted: every vote lands on the true map centre."""
    rng = np.random.default_rng(5)
    h, w = 120, 160
    query_xy = rng.uniform(0, [w, h], (20, 2))
    query_angle = rng.uniform(0, 360, 20)
    yaw = math.radians(yaw_deg)
    rotation = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    centre = np.array([812.5, 433.0])
    map_xy = centre + (query_xy - ((w - 1) / 2, (h - 1) / 2)) @ rotation.T
    map_angle = (query_angle + yaw_deg) % 360
    np.testing.assert_allclose(vote_centres(query_xy, query_angle, map_xy, map_angle, (h, w)),
                               np.tile(centre, (20, 1)), atol=1e-6)


def test_vote_peaks_find_planted_clusters_among_scattered_votes():
    rng = np.random.default_rng(6)
    strong = rng.normal((400.0, 250.0), 3.0, (12, 2))
    weak = rng.normal((90.0, 610.0), 3.0, (5, 2))
    scattered = rng.uniform(0, 1000, (30, 2))
    windows = vote_peaks(np.vstack([scattered, weak, strong]), 25.0, peaks=3, min_votes=4)
    assert len(windows) >= 2
    (x, y, radius), (x2, y2, _) = windows[0], windows[1]
    assert radius == 25.0 and math.hypot(x - 400, y - 250) <= 4 and math.hypot(x2 - 90, y2 - 610) <= 6
    assert vote_peaks(scattered[:3], 25.0, peaks=3, min_votes=4) == []
    assert vote_peaks(np.full((5, 2), -100.0), 25.0, peaks=3, min_votes=4) == []  # far off the map

def test_orb_keeps_every_keypoint_with_its_pyramid_level(orb_map):
    extras = orb_map.extras
    assert extras["orb_octave"].shape == extras["orb_angle"].shape
    assert set(np.unique(extras["orb_octave"])) <= set(range(methods.get("orb").config.levels))
    # Every level's descriptors: the map keeps far more than one level's worth.
    assert len(np.unique(extras["orb_octave"])) >= 4


def test_orb_window_lists_exactly_the_keypoints_inside(orb_map):
    index = methods.get("orb").index(orb_map)
    xy, octave = orb_map.extras["orb_xy"], orb_map.extras["orb_octave"]
    window = (150.0, 120.5, 420.0, 333.0)
    inside = (xy[:, 0] >= window[0]) & (xy[:, 0] <= window[2]) & (xy[:, 1] >= window[1]) & (xy[:, 1] <= window[3])
    for level in range(3):
        expected = np.flatnonzero(inside & (octave == level))
        np.testing.assert_array_equal(np.sort(index.in_window(level, window)), expected)
    assert index.in_window(99, window).size == 0


def test_orb_index_survives_pickling_and_is_deterministic(orb_map, survey):
    method = methods.get("orb")
    query = _rotated_query(survey, (300.0, 260.0), 0.3, (60, 120), seed=1)
    first = method.locate(orb_map, query)
    rebuilt = pickle.loads(pickle.dumps(method.index(orb_map)))
    orb_map.cache.clear()
    orb_map.cache[("orb_index", method.config.lsh_tables, method.config.lsh_key_bits, method.config.seed)] = rebuilt
    assert method.locate(orb_map, query) == first


def test_orb_map_without_levels_is_refused(orb_map):
    old = type(orb_map)(**{**orb_map.__dict__, "extras": {k: v for k, v in orb_map.extras.items()
                                                         if k != "orb_octave"}, "cache": {}})
    with pytest.raises(UserError, match="rebuild"):
        methods.get("orb").locate(old, np.zeros((60, 120), np.uint8))


@pytest.mark.parametrize("config", [{"lsh_key_bits": 0}, {"lsh_key_bits": 40}, {"lsh_tables": 0},
                                    {"angle_error_deg": 90.0}, {"vote_peaks": 0}, {"min_votes": 0}])
def test_bad_orb_search_config_is_refused(config):
    with pytest.raises(UserError):
        methods.get("orb", **config)


@pytest.mark.parametrize("config", [{"coarse_levels": 5}, {"candidates": 0}])
def test_bad_phase_corr_search_config_is_refused(config):
    with pytest.raises(UserError):
        methods.get("phase_corr", **config)



def test_thin_long_window_is_still_searched():
    """More placements than the exhaustive limit, yet thinner than a coarse pixel: searched at full resolution."""
    wide = normalize_gray(make_texture((600, 1600), seed=4).astype(np.float32), mean=0.0, std=1.0)
    searcher = PhaseSearcher(wide, levels=4)
    x, y, h, w = 700, 9, 200, 300
    template = _noisy(wide[y:y + h, x:x + w], 3)
    window = (0, 1, wide.shape[1] - w, 15)  # 1301 × 15 placements, no coarse row (every 16 px) inside
    peak = searcher.locate(template, window=window, candidates=8)
    assert abs(peak.x - x) <= 0.5 and abs(peak.y - y) <= 0.5
