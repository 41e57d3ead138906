"""A tracking window: one correlation of the crop's on-map part finds a planted place, turn and all."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from groundmap import methods
from groundmap.methods.core._features import to_gray
from groundmap.methods.tracking._bank import crop_shape, turned_crop
from groundmap.methods.tracking._window import (
    MIN_ON_MAP_SHARE,
    Part,
    enough_on_map,
    mapped_part,
    on_map_part,
    window_match,
)
from support.mcap import PlantedFloor


@pytest.fixture(scope="module")
def floor():
    return PlantedFloor(seed=7)


@pytest.fixture(scope="module")
def method():
    return methods.get("i20_ratio", robust=True, yaw_search="phase")


@pytest.fixture(scope="module")
def gmap(floor, method):
    return method.build_map(floor.survey)


def _turned_frame(floor, centre, yaw_deg):
    """The frame at ``centre`` turned by ``yaw_deg`` about its centre (the camera turned the other way)."""
    image = floor.cut(centre).astype(np.float32)
    h, w = image.shape
    turn = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), yaw_deg, 1.0)
    return cv2.warpAffine(image, turn, (w, h), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REFLECT_101)


@pytest.mark.parametrize("shift", [(0.0, 0.0), (3.4, -2.7), (-5.2, 4.1)])
def test_a_window_finds_the_planted_place_off_its_prediction(floor, method, gmap, shift):
    centre = (floor.x_range[0] + 40.5, floor.y_range[0] + 30.5)
    truth = floor.to_map(gmap, centre)
    crop = turned_crop(to_gray(floor.cut(centre)), 0.0, crop_shape(floor.FRAME))
    near = (truth[0] + shift[0], truth[1] + shift[1])
    found = window_match(method, gmap, crop, near, 8.0)
    assert found.verdict != "window_edge" and found.score > 0.9
    assert math.hypot(found.x_px - truth[0], found.y_px - truth[1]) < 1.0   # the planted map's own offset
    # the method's own windowed locate (its turned fallbacks, its rule) puts it at the same place
    full = method.locate(gmap, crop, near=near, radius_px=8.0)
    assert math.hypot(found.x_px - full.x_px, found.y_px - full.y_px) < 0.05 and found.yaw == pytest.approx(full.yaw)


def test_the_residual_turn_is_read_from_the_match(floor, method, gmap):
    centre = (floor.x_range[0] + 40.5, floor.y_range[0] + 30.5)
    truth = floor.to_map(gmap, centre)
    shape = crop_shape(floor.FRAME)
    upright = window_match(method, gmap, turned_crop(_turned_frame(floor, centre, 0.0), 0.0, shape), truth, 6.0)
    turned = window_match(method, gmap, turned_crop(_turned_frame(floor, centre, 1.5), 0.0, shape), truth, 6.0)
    # the picture turned counter-clockwise on the screen by 1.5°: the yaw read grows by as much (to the
    # phase's precision on this fine random texture)
    assert abs(math.degrees(turned.yaw - upright.yaw) - 1.5) < 0.5
    assert math.hypot(turned.x_px - upright.x_px, turned.y_px - upright.y_px) < 0.5


def test_a_place_beyond_the_window_lies_on_its_edge(floor, method, gmap):
    centre = (floor.x_range[0] + 40.5, floor.y_range[0] + 30.5)
    truth = floor.to_map(gmap, centre)
    crop = turned_crop(to_gray(floor.cut(centre)), 0.0, crop_shape(floor.FRAME))
    found = window_match(method, gmap, crop, (truth[0] + 12.0, truth[1]), 4.0)
    assert found.verdict == "window_edge" or found.score < 0.5


def test_near_the_edge_only_the_part_on_the_map_is_searched(floor, method, gmap):
    shape = crop_shape(floor.FRAME)
    h, w = shape
    big_h, big_w = gmap.shape
    # away from the edge: all of it
    assert on_map_part((big_h, big_w), shape, (big_w / 2, big_h / 2), 5.0) == Part(0, h, 0, w)
    # the crop's left third past the map's left edge: its right two thirds, less the window's reach
    near = ((w - 1) / 2.0 - w / 3.0, big_h / 2)
    part = on_map_part((big_h, big_w), shape, near, 5.0)
    assert (part.r0, part.r1, part.c1) == (0, h, w) and w / 3 + 5 < part.c0 < w / 3 + 8
    assert enough_on_map(part, shape)
    # most of it past the edge: too little to decide
    far = on_map_part((big_h, big_w), shape, ((w - 1) / 2.0 - 0.7 * w, big_h / 2), 5.0)
    assert far.share(shape) < MIN_ON_MAP_SHARE and not enough_on_map(far, shape)


def test_the_on_map_part_of_a_crop_at_the_edge_is_found_where_the_crop_is(floor, method, gmap):
    """A crop whose left part the map does not hold (blanked): its on-map part, searched alone, puts the
    crop's centre at the true place."""
    shape = crop_shape(floor.FRAME)
    centre = (floor.x_range[0] + 40.5, floor.y_range[0] + 30.5)
    truth = floor.to_map(gmap, centre)
    crop = turned_crop(to_gray(floor.cut(centre)), 0.0, shape).copy()
    crop[:, :40] = 0.0   # what the map does not hold
    found = window_match(method, gmap, crop, (truth[0] + 2.0, truth[1] - 1.0), 6.0, Part(0, shape[0], 40, shape[1]))
    whole = window_match(method, gmap, turned_crop(to_gray(floor.cut(centre)), 0.0, shape), truth, 6.0)
    assert found.score > 0.9 and math.hypot(found.x_px - whole.x_px, found.y_px - whole.y_px) < 0.3


def test_the_mosaics_empty_border_is_cut_from_the_part_searched(floor, method, gmap):
    """A map whose left band no survey frame covered (features 0 inside its rectangle): the part searched
    leaves the band and the window's reach out, and still puts the crop's centre where the whole map does."""
    import copy

    shape = crop_shape(floor.FRAME)
    h, w = shape
    centre = (floor.x_range[0] + 40.5, floor.y_range[0] + 30.5)
    truth = floor.to_map(gmap, centre)
    band = int(truth[0] - (w - 1) / 2.0) + 40   # map columns 0..band-1 unmapped: the crop's first 40 or so
    ragged = copy.copy(gmap)
    ragged.features, ragged.cache = gmap.features.copy(), {}
    ragged.features[:, :band] = 0
    assert on_map_part(ragged.shape, shape, truth, 6.0) == Part(0, h, 0, w)
    part = mapped_part(ragged, shape, truth, 6.0)
    assert (part.r0, part.r1, part.c1) == (0, h, w) and 40 + 6 <= part.c0 <= 40 + 9
    assert mapped_part(gmap, shape, truth, 6.0) == Part(0, h, 0, w)   # a whole mosaic: all of it
    crop = turned_crop(to_gray(floor.cut(centre)), 0.0, shape)
    found = window_match(method, ragged, crop, (truth[0] + 2.0, truth[1] - 1.0), 6.0, part)
    whole = window_match(method, gmap, crop, truth, 6.0)
    assert found.score > 0.9 and math.hypot(found.x_px - whole.x_px, found.y_px - whole.y_px) < 0.3
