"""Yaw (and scale) of a query relative to the map: planted turns are recovered."""

import cv2
import numpy as np
import pytest

from groundmap.methods.core._features import i20_ratio
from groundmap.methods.core._peaks import find_peak
from groundmap.methods.core._scores import schwartz_scores
from groundmap.methods.core._search import MapSearcher
from groundmap.methods.locate._robust import Locator
from groundmap.methods.locate._rules import ThresholdRule
from groundmap.methods.locate._yaw import rotation_search, tensor_yaw, turn_features, warp_view

H, W = 240, 320


def _wood(seed: int, size: int = 640, grain_deg: float = 25.0, isotropic: float = 0.3) -> np.ndarray:
    """Oriented grain (noise smeared along one direction) plus some isotropic detail."""
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), 1.0)
    k = np.zeros((31, 31), np.float32)
    k[15, :] = np.hanning(31)
    rot = cv2.getRotationMatrix2D((15, 15), -grain_deg, 1.0)  # cv2 angles turn the other way
    kernel = cv2.warpAffine(k, rot, (31, 31))
    grain = cv2.filter2D(noise, -1, kernel / kernel.sum())
    detail = cv2.GaussianBlur(rng.standard_normal((size, size)).astype(np.float32), (0, 0), 1.5)
    img = grain / grain.std() + isotropic * detail / detail.std()
    return (128 + 40 * img).astype(np.float32)


def _centre_crop(image, h=H, w=W):
    y0, x0 = (image.shape[0] - h) // 2, (image.shape[1] - w) // 2
    return image[y0:y0 + h, x0:x0 + w]


def _query(big, yaw, scale=1.0):
    """The map window at the big image's centre seen by a camera turned by ``yaw``."""
    return _centre_crop(warp_view(big, yaw, scale))


def test_rotation_search_recovers_yaw_and_scale_with_schwartz_score():
    big = _wood(seed=3)
    yaw, scale = np.radians(-2.3), 1.02
    query = _query(big, yaw, scale)
    margin = 6
    window = _centre_crop(big, H + 2 * margin, W + 2 * margin)
    inner = (slice(30, H - 30), slice(40, W - 40))  # away from the reflected corners

    def score(a, s):
        back = warp_view(query, -a, 1.0 / s)[inner]
        return find_peak(schwartz_scores(window - window.mean(), back - back.mean())).score

    found = rotation_search(score, np.radians(np.arange(-3.0, 3.01, 0.5)), scales=[0.97, 0.985, 1.0, 1.015, 1.03])
    assert np.degrees(found.yaw) == pytest.approx(-2.3, abs=0.2)
    assert found.scale == pytest.approx(1.02, abs=0.005)
    assert found.scores.shape == (13, 5)
    assert found.score > 0.9


def test_warp_view_round_trip_and_quarter_turn():
    big = _wood(seed=5, size=400)
    there = warp_view(big, np.radians(2.0), 1.03)
    back = warp_view(there, np.radians(-2.0), 1 / 1.03)
    core = (slice(60, 340), slice(60, 340))
    # only the two interpolations differ (control: the turned image itself is far off)
    assert np.abs(back[core] - big[core]).mean() < 0.15 * np.abs(there[core] - big[core]).mean()
    np.testing.assert_array_equal(warp_view(big, 0.0), big)
    # a quarter turn about the centre: output pixel (u, v) shows input c + R(90°)(q − c)
    square = np.arange(25, dtype=np.float32).reshape(5, 5)
    turned = warp_view(square, np.pi / 2)
    assert turned[2, 4] == square[4, 2]   # q − c = (+2, 0) → input offset (0, +2)


def test_rotation_search_rejects_unordered_grid():
    from groundmap.errors import UserError
    with pytest.raises(UserError, match="increasing"):
        rotation_search(lambda a, s: 0.0, [0.1, 0.0])


def _view_at(big, centre, yaw, scale, shape=(H, W)):
    """What a camera centred on map point ``centre`` sees when turned by ``yaw`` and scaled."""
    h, w = shape
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    lin = scale * np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    m = np.hstack([lin, (np.asarray(centre) - lin @ c)[:, None]])
    return cv2.warpAffine(big, m, (w, h), flags=cv2.INTER_LANCZOS4 | cv2.WARP_INVERSE_MAP)


@pytest.mark.parametrize("yaw_deg, scale", [(2.5, 1.02), (-3.0, 0.975), (0.0, 1.0)])
def test_grid_locate_recovers_place_yaw_and_scale(yaw_deg, scale):
    """The yaw and scale searched on a grid around the first place (any features)."""
    big = _wood(seed=6, size=700)
    searcher = MapSearcher(i20_ratio(big))
    centre = (402.3, 297.6)
    query = _view_at(big, centre, np.radians(yaw_deg), scale)
    found = Locator(searcher, i20_ratio, query, scales=(0.97, 0.985, 1.0, 1.015, 1.03)).locate()
    assert found.x_px == pytest.approx(centre[0], abs=0.5)
    assert found.y_px == pytest.approx(centre[1], abs=0.5)
    assert np.degrees(found.yaw) == pytest.approx(yaw_deg, abs=0.2)
    assert found.scale == pytest.approx(scale, abs=0.01)
    plain = searcher.locate(i20_ratio(query))
    if yaw_deg:
        assert found.score > plain.score + 0.05   # turning back matches clearly better


@pytest.mark.parametrize("yaw_deg", [1.2, -2.0, 0.0])
def test_tensor_yaw_reads_the_planted_turn_from_the_match(yaw_deg):
    """The phase of the unturned match is twice the turn (I20/|I11| features): no yaw search needed."""

    big = _wood(seed=6, size=700)
    searcher = MapSearcher(i20_ratio(big))
    query = i20_ratio(_view_at(big, (402.3, 297.6), np.radians(yaw_deg), 1.0))
    place = searcher.locate(query)
    assert np.degrees(tensor_yaw(query, searcher.image, place)) == pytest.approx(yaw_deg, abs=0.25)


@pytest.mark.parametrize("yaw_deg, scale", [(1.5, 1.0), (-2.5, 1.015)])
def test_phase_yaw_locate_stops_at_a_passing_stage_and_nulls_see_every_stage(yaw_deg, scale):

    big = _wood(seed=6, size=700)
    searcher = MapSearcher(i20_ratio(big))
    centre = (402.3, 297.6)
    query = _view_at(big, centre, np.radians(yaw_deg), scale)
    plain = searcher.locate(i20_ratio(query))

    class Counting:   # the searcher, counting its whole-map searches (one per stage)
        def __init__(self):
            self.global_searches = 0

        def __getattr__(self, name):
            return getattr(searcher, name)

        def locate(self, template, **options):
            self.global_searches += options.get("window") is None
            return searcher.locate(template, **options)

    counted = Counting()
    quick = Locator(counted, i20_ratio, query, analytic_yaw=True, rule=ThresholdRule(0.5 * plain.score)).locate()
    assert counted.global_searches == 1      # the first stage passed: no fallback search
    counted.global_searches = 0
    thorough = Locator(counted, i20_ratio, query, analytic_yaw=True, rule=None).locate()
    assert counted.global_searches == 3      # a null sample runs every stage (unturned and ±3°)
    assert quick.score >= plain.score - 1e-6             # the polished place scores at least the first
    assert thorough.score >= quick.score - 1e-6
    for found in (quick, thorough):
        assert found.x_px == pytest.approx(centre[0], abs=0.5)
        assert found.y_px == pytest.approx(centre[1], abs=0.5)
        assert np.degrees(found.yaw) == pytest.approx(yaw_deg, abs=0.3)


@pytest.mark.parametrize("yaw_deg, scale", [(3.0, 1.0), (-2.0, 1.02), (3.0, 0.98)])
def test_moved_orientation_features_are_those_of_the_warped_picture(yaw_deg, scale):
    """What the robust locate's turned and scaled searches use instead of computing the features again."""

    crop = _wood(seed=8, size=400)[100:300, 50:350]
    yaw, margin = np.radians(yaw_deg), 12
    warped = i20_ratio(warp_view(crop, -yaw, 1.0 / scale, interpolation=cv2.INTER_CUBIC))[margin:-margin, margin:-margin]
    moved = turn_features(i20_ratio(crop), yaw, scale=scale, margin=margin, phase=True)

    def score(a):
        return abs(np.vdot(a, warped)) / (np.linalg.norm(a) * np.linalg.norm(warped))

    assert score(moved) > 0.995
    assert abs(np.degrees(np.angle(np.vdot(moved, warped)))) < 0.2   # the phase a turned-back picture has
    if scale != 1.0:   # the scale's direction matters
        assert score(turn_features(i20_ratio(crop), yaw, scale=1.0 / scale, margin=margin)) < score(moved) - 0.01
