"""Every registered method builds a map of a small survey and locates crops cut from known places."""

import numpy as np
import pytest

import groundmap
from groundmap import methods
from groundmap.datasets import Session, UserError
from groundmap.methods import Estimate, GroundMap
from support.surveys import make_survey, texture_to_map

METHODS = ["gray9", "gray17", "log", "i20_angle", "i20_ratio", "phase_corr", "orb"]
SIZES = [(60, 120), (120, 160), (200, 300)]
# Top-left corners in the floor texture: inside a column, across a column seam, across stops.
PLACES = [(40, 60), (300, 250), (430, 405)]


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=3, stops=5, error_px=3, seed=0)


@pytest.fixture(scope="module")
def maps(survey):
    return {name: methods.get(name).build_map(survey.session) for name in METHODS}


def _query(survey, x, y, h, w, seed=0):
    """A crop of the floor as a new picture would show it: other gain, offset and noise."""
    rng = np.random.default_rng(seed)
    crop = survey.crop(x, y, h, w).astype(float)
    return np.clip(np.rint(1.05 * crop + 4 + rng.normal(0, 1.0, crop.shape)), 0, 255).astype(np.uint8)


def _truth(gmap, survey, x, y, h, w) -> np.ndarray:
    return np.array([x + (w - 1) / 2, y + (h - 1) / 2]) + texture_to_map(gmap, survey)


def test_registry_lists_every_method_and_default():
    names = methods.names()
    assert names[:5] == METHODS[:5] and set(METHODS) <= set(names)
    assert methods.DEFAULT_METHOD == "i20_ratio_global" and methods.DEFAULT_METHOD in names
    assert all(cls.description for cls in methods.available().values())


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
@pytest.mark.parametrize("name", METHODS)
def test_locates_crop_at_its_known_place(maps, survey, name, size):
    gmap, method = maps[name], methods.get(name)
    tolerance = 2.0 if name == "orb" else 1.0
    h, w = size
    for k, (x, y) in enumerate(PLACES):
        est = method.locate(gmap, _query(survey, x, y, h, w, seed=k))
        assert est.located, (name, size, (x, y))
        error = np.hypot(*(np.array([est.x_px, est.y_px]) - _truth(gmap, survey, x, y, h, w)))
        assert error <= tolerance, (name, size, (x, y), error)
        assert 0.0 <= est.confidence <= 1.0 and est.score > 0
        assert abs(est.yaw) < 0.01


@pytest.mark.parametrize("name", METHODS)
def test_tracking_window_restricts_the_search(maps, survey, name):
    gmap, method = maps[name], methods.get(name)
    x, y, h, w = 300, 250, 120, 160
    query = _query(survey, x, y, h, w)
    truth = _truth(gmap, survey, x, y, h, w)
    near = truth + (6.0, -5.0)
    est = method.locate(gmap, query, near=tuple(near), radius_px=12)
    assert est.located and np.hypot(est.x_px - truth[0], est.y_px - truth[1]) <= (2.0 if name == "orb" else 1.0)
    # A window that excludes the true place cannot return it.
    far = truth + (150.0, 0.0)
    est = method.locate(gmap, query, near=tuple(far), radius_px=10)
    if est.located:
        assert abs(est.x_px - far[0]) <= 11 and abs(est.y_px - far[1]) <= 11


@pytest.mark.parametrize("name", ["gray9", "gray17", "log", "i20_angle", "i20_ratio"])
def test_a_window_just_missing_the_true_place_is_not_located(maps, survey, name):
    """The true place 4 px beyond the window's left edge: the best inside is on that edge, no match."""
    gmap, method = maps[name], methods.get(name)
    x, y, h, w = 300, 250, 120, 160
    query, truth = _query(survey, x, y, h, w), _truth(gmap, survey, x, y, h, w)
    est = method.locate(gmap, query, near=(truth[0] + 14.0, truth[1]), radius_px=10)
    assert not est.located and est.x_px == pytest.approx(truth[0] + 4.0, abs=1.0)
    assert method.locate(gmap, query, near=(truth[0] + 6.0, truth[1]), radius_px=10).located


@pytest.mark.parametrize("name", METHODS)
def test_a_prior_needs_both_parts_and_a_positive_radius(maps, survey, name):
    gmap, method = maps[name], methods.get(name)
    query = _query(survey, 300, 250, 120, 160)
    for near, radius in (((300.0, 250.0), None), (None, 10.0), ((300.0, 250.0), 0.0), ((300.0, 250.0), -5.0)):
        with pytest.raises(UserError, match="radius"):
            method.locate(gmap, query, near=near, radius_px=radius)
    with pytest.raises(UserError, match="give both"):
        groundmap.locate(gmap, query, near=(300.0, 250.0))


@pytest.mark.parametrize("name", METHODS)
def test_map_round_trip_keeps_locate_results(maps, survey, name, tmp_path):
    gmap, method = maps[name], methods.get(name)
    gmap.save(tmp_path / "m.gmap")
    back = GroundMap.load(tmp_path / "m.gmap")
    assert back.method == name and back.config == method.config_dict()
    np.testing.assert_array_equal(back.placements, gmap.placements)
    assert set(back.extras) == set(gmap.extras)
    query = _query(survey, 430, 405, 120, 160)
    assert methods.get(back.method, **back.config).locate(back, query) == method.locate(gmap, query)


def test_map_records_survey_and_build(maps, survey):
    gmap = maps["gray9"]
    np.testing.assert_array_equal(gmap.frame_poses, survey.session.poses_array())
    assert np.isnan(gmap.placements[1::2][:2, 0]).all() and not np.isnan(gmap.placements[0, 0])
    assert gmap.frame_size == (240, 320) and gmap.mm_per_px == 1.25
    assert gmap.meta["build_s"] > 0 and gmap.meta["mosaic"]["every_other"] is True
    assert gmap.meta["plan"]["columns"] == 3
    # Poses are nominal, the truth is a few px off: the floor fit is within a few mm.
    x_m, y_m = gmap.to_floor(*maps["gray17"].placements[7, :2])
    assert np.hypot(x_m - survey.session.frames[7].pose.x_m, y_m - survey.session.frames[7].pose.y_m) < 0.008


def test_feature_maps_have_the_method_dtype(maps):
    assert maps["i20_ratio"].features.dtype == np.complex64
    assert maps["i20_angle"].features.dtype == np.float32
    orb = maps["orb"].extras
    assert orb["orb_descriptors"].dtype == np.uint8 and orb["orb_descriptors"].shape[1] == 32
    assert len(orb["orb_xy"]) == len(orb["orb_angle"]) == len(orb["orb_size"]) > 1000


@pytest.mark.parametrize("name", METHODS)
def test_bad_queries_fail_clearly(maps, name):
    gmap, method = maps[name], methods.get(name)
    with pytest.raises(UserError):
        method.locate(gmap, np.zeros((60, 120), np.complex64))
    with pytest.raises(UserError):
        method.locate(gmap, np.zeros((0, 0), np.uint8))
    with pytest.raises(UserError):
        method.locate(gmap, np.zeros((60, 120, 2), np.uint8))
    for image in (np.full((120, 160), 128, np.uint8), np.zeros((gmap.shape[0] + 1, 100), np.uint8),
                  np.random.default_rng(0).integers(0, 255, (gmap.shape[0] + 5, gmap.shape[1] + 5), np.uint8)):
        est = method.locate(gmap, image)
        assert isinstance(est, Estimate) and not est.located
    textured = np.random.default_rng(1).integers(0, 255, (60, 120), np.uint8)
    with pytest.raises(UserError):
        method.locate(gmap, textured, near=(float("nan"), 3.0), radius_px=5)
    assert not method.locate(gmap, textured, near=(-1000.0, -1000.0), radius_px=5).located


def test_map_of_another_method_is_refused(maps, survey):
    with pytest.raises(UserError, match="built by method 'gray17'"):
        methods.get("log").locate(maps["gray17"], _query(survey, 40, 60, 60, 120))


@pytest.mark.parametrize("config", [{"colour": 1}, {"mosaic": "spiral"},
                                    {"stop_search_px": -1}, {"log_size": 4}])
def test_bad_config_is_refused(config):
    with pytest.raises(UserError):
        methods.get("log", **config)


def test_unknown_method_and_missing_scale(survey):
    with pytest.raises(UserError, match="unknown method"):
        methods.get("sift")
    with pytest.raises(UserError, match="mm_per_px"):
        methods.get("gray17").build_map(Session(survey.session.frames, None, "survey", survey.session.meta))


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04 not really a zip", b"garbage" * 100])
def test_corrupt_map_file_is_refused(tmp_path, content):
    path = tmp_path / "bad.gmap"
    path.write_bytes(content)
    with pytest.raises(UserError):
        GroundMap.load(path)


@pytest.mark.parametrize("overrides, message", [
    ({"sigma1": "abc"}, "sigma1='abc': need a finite number"),
    ({"eps": float("nan")}, "eps=nan: need a finite number"),
    ({"stop_search_px": 2.5}, "stop_search_px=2.5: need a whole number"),
    ({"candidates": "4"}, "candidates='4': need a whole number"),
    ({"robust": "yes"}, "robust='yes': need true or false"),
    ({"scales": 3}, "scales=3: need a list"),
    ({"mosaic": 3}, "mosaic=3: need text"),
])
def test_library_config_values_are_checked_like_the_command_line(overrides, message):
    with pytest.raises(UserError, match=f"method 'i20_ratio': {message}".replace("(", r"\(").replace("[", r"\[")):
        methods.get("i20_ratio", **overrides)


def test_a_whole_number_stands_for_a_float_field():
    assert methods.get("i20_ratio", sigma1=2).config.sigma1 == 2.0
    assert isinstance(methods.get("i20_ratio", sigma1=2).config.sigma1, float)
