"""Crop and part geometry: where each test area lies and where its centre lands in the map."""

import math

import numpy as np
import pytest

from groundmap.bench._crops import centred_crop, cuts_for, parse_crop
from groundmap.bench._truth import cut_centres_floor, map_relative_truth
from groundmap.datasets import Pose, UserError, pixel_to_floor

IMAGE = (240, 320)
MM = 1.25


@pytest.mark.parametrize("text, expected", [("200x300", (200, 300)), (" 60 X 120 ", (60, 120)), ("1x1", (1, 1))])
def test_parse_crop(text, expected):
    assert parse_crop(text) == expected


@pytest.mark.parametrize("text", ["200", "0x10", "ax3", "10x-3", "10x10x10", ""])
def test_parse_crop_refuses_bad_text(text):
    with pytest.raises(UserError, match="HxW"):
        parse_crop(text)


def test_thesis_crops_are_centred():
    full, partial = cuts_for(["200x300", "120x160", "60x120"], ["full"], IMAGE)
    assert [(c.crop, c.row0, c.col0) for c in full] == [("200x300", 20, 10), ("120x160", 60, 80),
                                                        ("60x120", 90, 100)]
    assert all(c.centre_offset(IMAGE) == (0.0, 0.0) for c in full) and partial == ()


def test_parts_are_thirds_of_fig_5_2():
    _, parts = cuts_for([], ["top", "middle", "bottom"], IMAGE)
    assert [(p.part, p.crop, p.row0, p.col0) for p in parts] == [
        ("top", "80x160", 0, 80), ("middle", "80x160", 80, 80), ("bottom", "80x160", 160, 80)]
    assert [p.centre_offset(IMAGE) for p in parts] == [(0.0, -80.0), (0.0, 0.0), (0.0, 80.0)]
    image = np.arange(240 * 320).reshape(IMAGE)
    np.testing.assert_array_equal(parts[2].apply(image), image[160:240, 80:240])


def test_uneven_crop_reports_its_half_pixel_offset():
    cut = centred_crop(239, 320, IMAGE)
    assert cut.row0 == 0 and cut.centre_offset(IMAGE) == (0.0, -0.5)


def test_crop_larger_than_image_is_a_user_error():
    with pytest.raises(UserError, match="larger than the query images"):
        cuts_for(["300x200"], ["full"], IMAGE)
    with pytest.raises(UserError, match="choose one or more"):
        cuts_for(["20x20"], ["side"], IMAGE)


@pytest.mark.parametrize("yaw", [0.0, 0.4, -2.0, math.pi / 2])
def test_cut_centre_on_floor_follows_the_pixel_convention(yaw):
    pose = Pose(1.2, 0.7, yaw)
    full, parts = cuts_for(["200x300", "60x120"], ["full", "top", "bottom"], IMAGE)
    for cut in full + parts:
        h, w = cut.size
        expected = pixel_to_floor(pose, cut.col0 + (w - 1) / 2, cut.row0 + (h - 1) / 2, IMAGE[1], IMAGE[0], MM)
        got = cut_centres_floor(np.array([[pose.x_m, pose.y_m, yaw]]), cut.centre_offset(IMAGE), MM)[0]
        np.testing.assert_allclose(got, expected, atol=1e-12)


def test_cut_truth_lands_on_the_cut_content_in_the_map():
    """Plant: the map is a texture with frames placed at their poses; every cut's
    map-relative truth must be the centre of the identical map window."""
    rng = np.random.default_rng(3)
    floor = rng.integers(0, 256, (700, 900), dtype=np.uint8)
    s = MM / 1000
    centres = [(159.5 + 200 * i, 119.5 + 150 * j) for i in range(3) for j in range(3)]   # floor px
    poses = np.array([[x * s, y * s, 0.0] for x, y in centres])
    placements = np.array([[x, y, 0.0] for x, y in centres])
    left, top = 237, 181
    image = floor[top:top + 240, left:left + 320]
    query = np.array([[(left + 159.5) * s, (top + 119.5) * s, 0.0]])
    full, parts = cuts_for(["200x300", "120x160", "60x120"], ["full", "top", "middle", "bottom"], IMAGE)
    for cut in full + parts:
        h, w = cut.size
        point = cut_centres_floor(query, cut.centre_offset(IMAGE), MM)
        x, y = map_relative_truth(point, poses, placements, (240, 320), MM)[0]
        x0, y0 = x - (w - 1) / 2, y - (h - 1) / 2
        assert (x0, y0) == pytest.approx((round(x0), round(y0)), abs=1e-6)
        window = floor[round(y0):round(y0) + h, round(x0):round(x0) + w]
        np.testing.assert_array_equal(window, cut.apply(image), err_msg=f"{cut}")
