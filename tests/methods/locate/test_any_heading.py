"""Locate at any heading: keypoints propose place and yaw, the Schwartz score verifies, on planted turns."""

import math

import cv2
import numpy as np
import pytest

from groundmap import methods
from groundmap.methods.core._features import to_gray
from groundmap.methods.locate._any_heading import hypotheses, locate_any_heading, map_keypoints, map_patch
from support.surveys import make_survey, texture_to_map


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=3, stops=5, error_px=3, seed=2)


@pytest.fixture(scope="module")
def gmap(survey):
    return methods.get("i20_ratio").build_map(survey.session)


def _turned_query(texture, centre, yaw, shape=(120, 160), seed=0):
    """What a camera at texture point ``centre`` turned by ``yaw`` sees: query pixel q shows
    ``centre + R(yaw)(q − c_q)``; another day's gain and noise."""
    h, w = shape
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, -s], [s, c]])
    m = np.hstack([rotation, (np.asarray(centre) - rotation @ np.array([(w - 1) / 2, (h - 1) / 2]))[:, None]])
    view = cv2.warpAffine(texture.astype(np.float32), m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    rng = np.random.default_rng(seed)
    return np.clip(np.rint(1.05 * view + 4 + rng.normal(0, 1.0, view.shape)), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("yaw_deg", [-150.0, -90.0, 37.0, 120.0, 180.0])
def test_a_query_at_any_heading_is_found_with_its_yaw(gmap, survey, yaw_deg):
    centre = (330.0, 400.0)                     # texture px, inside the survey
    query = _turned_query(survey.texture, centre, math.radians(yaw_deg))
    method = methods.get("i20_ratio")
    found = locate_any_heading(method.features, gmap.features, gmap, to_gray(query), phase_yaw=True)
    truth = np.asarray(centre) + texture_to_map(gmap, survey)
    assert found is not None and found.score > 0.8
    assert math.hypot(found.x_px - truth[0], found.y_px - truth[1]) < 1.0
    assert abs(math.degrees(math.remainder(found.yaw - math.radians(yaw_deg), 2 * math.pi))) < 0.5


def test_hypotheses_propose_the_true_place_and_turn(gmap, survey):
    centre, yaw = (250.0, 300.0), math.radians(70.0)
    truth = np.asarray(centre) + texture_to_map(gmap, survey)
    proposed = hypotheses(map_keypoints(gmap), to_gray(_turned_query(survey.texture, centre, yaw)).astype(np.float32))
    best = proposed[0]
    assert math.hypot(best.x - truth[0], best.y - truth[1]) < 20.0
    assert abs(math.degrees(math.remainder(best.yaw - yaw, 2 * math.pi))) < 5.0


def test_a_null_sample_ignores_its_true_place(gmap, survey):
    centre = (330.0, 400.0)
    truth = np.asarray(centre) + texture_to_map(gmap, survey)
    query = to_gray(_turned_query(survey.texture, centre, math.radians(60.0)))
    method = methods.get("i20_ratio")
    found = locate_any_heading(method.features, gmap.features, gmap, query, phase_yaw=True,
                               away_from=(float(truth[0]), float(truth[1])))
    assert found is None or math.hypot(found.x_px - truth[0], found.y_px - truth[1]) > 100


def test_map_patch_turns_the_map_into_the_query_axes():
    image = np.arange(100 * 100, dtype=np.float32).reshape(100, 100)
    patch = map_patch(image, (50.0, 40.0), math.pi / 2, (11, 21))
    # query axes turned by 90°: patch +u runs along map +y
    assert patch[5, 10] == pytest.approx(image[40, 50]) and patch[5, 11] == pytest.approx(image[41, 50])
