"""Climbs and full-resolution refinement recover a planted placement from a guess a few pixels off.

The map is smooth noise; the template is a piece of it cut at a known
placement (whole or fractional pixels), so the true answer is known. Each
refinement starts from a wrong guess and must end on the truth within a
tolerance, and stay inside the window it is given.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from groundmap.methods.core._climb import ScoreCache, climb
from groundmap.methods.core._levels import Level, Query
from groundmap.methods.core._peaks import Peak
from groundmap.methods.core._refine import block_peak, climb_seeds, climb_template, refine_boxes
from support.textures import smooth_noise

TRUE_Y, TRUE_X = 57, 83
SHAPE = (40, 48)


def _map_and_template(dtype=np.float32, *, fraction=(0.0, 0.0), seed=3):
    image = smooth_noise((160, 200), seed, sigma=3.0, complex_=dtype == np.complex64)
    if fraction != (0.0, 0.0):    # the template cut at (TRUE_Y + fy, TRUE_X + fx)
        moved = ndimage.shift(image, (-fraction[0], -fraction[1]), order=3, mode="nearest")
    else:
        moved = image
    template = moved[TRUE_Y:TRUE_Y + SHAPE[0], TRUE_X:TRUE_X + SHAPE[1]].copy()
    return image, template


def test_climb_follows_steps_to_the_top_and_stops_after_its_moves():
    score = {x: -(x - 7) ** 2 for x in range(-20, 21)}

    def uphill(x):
        return max((x - 1, x, x + 1), key=score.get)

    assert climb(0, uphill, moves=20) == 7
    assert climb(0, uphill, moves=3) == 3                        # out of moves
    assert climb(7, lambda x: None, moves=5) == 7                 # None: already the best


def test_score_cache_scores_each_place_once_in_batches_and_centre_wins_a_tie():
    batches = []

    def score_many(places):
        batches.append(list(places))
        return [1.0 if p in ("a", "b") else 0.0 for p in places]

    cache = ScoreCache(score_many)
    assert cache.best(["a", "b", "c"], "b") == "b"                # a tie with the centre: the centre
    assert cache.best(["a", "c", "a"], "c") == "a"
    assert cache["d"] == 0.0
    assert batches == [["a", "b", "c"], ["d"]]                    # nothing scored twice


@pytest.mark.parametrize("dtype", [np.float32, np.complex64])
@pytest.mark.parametrize("guess", [(2, -3), (-3, 4), (0, 0)])
def test_climb_template_recovers_a_whole_pixel_placement(dtype, guess):
    image, template = _map_and_template(dtype)
    start = Peak(0.0, 0.0, 0.5, 0.0, TRUE_X + guess[1], TRUE_Y + guess[0])
    peak = climb_template(image, template, start, (0, 200), (0, 200), steps=8)
    assert (peak.iy, peak.ix) == (TRUE_Y, TRUE_X)
    assert abs(peak.y - TRUE_Y) < 0.05 and abs(peak.x - TRUE_X) < 0.05
    assert peak.score == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("fraction", [(0.3, -0.25), (-0.4, 0.2)])
def test_climb_template_finds_a_fractional_placement(fraction):
    image, template = _map_and_template(fraction=fraction)
    start = Peak(0.0, 0.0, 0.5, 0.0, TRUE_X + 2, TRUE_Y - 2)
    peak = climb_template(image, template, start, (0, 200), (0, 200), steps=8)
    assert abs(peak.y - (TRUE_Y + fraction[0])) < 0.15 and abs(peak.x - (TRUE_X + fraction[1])) < 0.15


def test_climb_template_stays_inside_its_window():
    image, template = _map_and_template()
    start = Peak(0.0, 0.0, 0.5, 0.0, TRUE_X - 6, TRUE_Y)
    peak = climb_template(image, template, start, (0, 200), (0, TRUE_X - 3), steps=8)
    assert peak.ix == TRUE_X - 4 and abs(peak.iy - TRUE_Y) <= 2   # the window's last column, nearest the truth
    assert peak.x <= TRUE_X - 3.5


def test_climb_template_with_stride_recovers_a_coarse_placement():
    image, _ = _map_and_template()
    template = image[TRUE_Y:TRUE_Y + 2 * SHAPE[0]:2, TRUE_X:TRUE_X + 2 * SHAPE[1]:2].copy()
    start = Peak(0.0, 0.0, 0.5, 0.0, TRUE_X + 2, TRUE_Y + 1)
    peak = climb_template(image, template, start, (0, 200), (0, 200), stride=2, steps=8)
    assert (peak.iy, peak.ix) == (TRUE_Y, TRUE_X)


@pytest.mark.parametrize("dtype", [np.float32, np.complex64])
def test_block_peak_finds_the_truth_in_a_block_around_it(dtype):
    image, template = _map_and_template(dtype)
    peak = block_peak(Level(image, eager=False), Query(template), (TRUE_Y - 6, TRUE_Y + 5),
                      (TRUE_X - 4, TRUE_X + 9), exclusion=4.0)
    assert (peak.iy, peak.ix) == (TRUE_Y, TRUE_X) and peak.score == pytest.approx(1.0, abs=1e-4)


@pytest.mark.parametrize("factor", [2, 4])
@pytest.mark.parametrize("off", [(1, -1), (-6, 7)])      # inside the first box, and past its edge (climbs on)
def test_refine_boxes_recovers_the_placement_from_a_coarse_seed(factor, off):
    image, template = _map_and_template(fraction=(0.2, -0.3))
    seeds = np.array([[(TRUE_Y + off[0]) / factor, (TRUE_X + off[1]) / factor]])
    valid = Level(image, eager=True).valid(SHAPE)
    (peak,) = refine_boxes(Level(image, eager=True), Query(template), seeds, factor, (0, valid[0]),
                           (0, valid[1]), exclusion=4.0)
    assert abs(peak.y - (TRUE_Y + 0.2)) < 0.2 and abs(peak.x - (TRUE_X - 0.3)) < 0.2


def test_refine_boxes_gives_a_box_below_the_bar_only_its_place():
    image, template = _map_and_template()
    full = Level(image, eager=True)
    seeds = np.array([[TRUE_Y / 2, TRUE_X / 2], [10.0, 10.0]])
    valid = full.valid(SHAPE)
    right, wrong = refine_boxes(full, Query(template), seeds, 2, (0, valid[0]), (0, valid[1]), 4.0, bar=0.9)
    assert (right.iy, right.ix) == (TRUE_Y, TRUE_X) and right.score > 0.99
    assert wrong.score < 0.9 and (wrong.x, wrong.y) == (wrong.ix, wrong.iy)   # no sub-pixel fit


@pytest.mark.parametrize("off", [(2, -2), (-3, 3)])
def test_climb_seeds_recovers_the_placement_on_smooth_features(off):
    image, template = _map_and_template(fraction=(-0.25, 0.35))
    full = Level(image, eager=False)
    seeds = np.array([[(TRUE_Y + off[0]) / 2, (TRUE_X + off[1]) / 2]])
    valid = full.valid(SHAPE)
    (peak,) = climb_seeds(full, Query(template), seeds, 2, (0, valid[0]), (0, valid[1]))
    assert abs(peak.y - (TRUE_Y - 0.25)) < 0.2 and abs(peak.x - (TRUE_X + 0.35)) < 0.2
    assert peak.second == 0.0


def test_refinement_never_answers_a_banned_place():
    image, template = _map_and_template()
    full, query = Level(image, eager=True), Query(template)
    query.banned = ((TRUE_Y - 2, TRUE_Y + 3, TRUE_X - 2, TRUE_X + 3),)
    valid = full.valid(SHAPE)
    seeds = np.array([[TRUE_Y / 2, TRUE_X / 2]])
    peaks = [*refine_boxes(full, query, seeds, 2, (0, valid[0]), (0, valid[1]), 4.0),
             *climb_seeds(full, query, seeds, 2, (0, valid[0]), (0, valid[1]))]
    assert peaks, "neither stage answered"
    for peak in peaks:
        assert peak.score < 0.999 and not (abs(peak.iy - TRUE_Y) <= 2 and abs(peak.ix - TRUE_X) <= 2)
