"""Off-map views whose texture the map also holds are found against the true floor and called copies."""

import numpy as np

from groundmap.bench._copies import COPY_NCC, TruthFloor, best_copy_ncc, mapped_mask, offmap_copies
from groundmap.bench._crops import cuts_for
from groundmap.datasets import Frame, Pose, Session
from support.textures import smooth_noise, to_uint8

MM = 1.25
S = MM / 1000
FRAME = (48, 64)


def floor_with_a_clone():
    """A 300×400 px floor (at the camera's scale) whose patch at (300, 200) is cloned from (60, 40)."""
    gray = to_uint8(smooth_noise((300, 400), 4, sigma=1.2))
    gray[200:248, 300:364] = gray[40:88, 60:124]
    return gray


def survey_over_the_left_half():
    """Survey frame centres (m) covering columns 0–190, rows 0–150 of the floor, yaw 0."""
    xs, ys = np.arange(31.5, 190, 60), np.arange(23.5, 150, 40)
    return np.array([(x * S, y * S, 0.0) for y in ys for x in xs])


def offmap_views(gray, top_lefts):
    h, w = FRAME
    return Session([Frame(i, i + 1, gray[y:y + h, x:x + w].copy(),
                          Pose((x + (w - 1) / 2) * S, (y + (h - 1) / 2) * S, 0.0))
                    for i, (x, y) in enumerate(top_lefts)], MM, "queries", {"offmap": True})


def test_a_cloned_view_is_a_copy_and_others_are_not():
    gray = floor_with_a_clone()
    truth = TruthFloor(gray, MM, 0.0, 0.0)
    views = offmap_views(gray, [(300, 200), (250, 40), (300, 100)])   # the clone, two plain off-map views
    full, _ = cuts_for(("48x64", "24x32"), ("full",), FRAME)
    copies = offmap_copies(truth, views, full, survey_over_the_left_half(), FRAME, MM)
    whole = copies[copies["crop"] == "48x64"].set_index("query")
    assert whole.loc[0, "copy"] and whole.loc[0, "copy_ncc"] > 0.95
    assert not whole.loc[1, "copy"] and not whole.loc[2, "copy"]
    assert whole.loc[1, "copy_ncc"] < COPY_NCC and whole.loc[2, "copy_ncc"] < COPY_NCC
    assert copies[copies["crop"] == "24x32"].set_index("query").loc[0, "copy"]   # its centre is cloned too


def test_a_clone_outside_the_mapped_area_is_no_copy():
    gray = floor_with_a_clone()
    truth = TruthFloor(gray, MM, 0.0, 0.0)
    far = np.array([(350 * S, 280 * S, 0.0)])               # the survey saw only the bottom right corner
    mask = mapped_mask(truth, far, FRAME, MM)
    assert mask[280, 350] == 1 and mask[60, 90] == 0
    ncc = best_copy_ncc(truth, mask, np.array([331.5 * S, 223.5 * S]), FRAME)
    assert not ncc >= COPY_NCC                               # NaN (no place fits) or low


def test_truth_at_another_scale_keeps_the_floor_positions():
    gray = floor_with_a_clone()
    fine = TruthFloor(np.kron(gray, np.ones((2, 2), np.uint8)), MM / 2, -S / 4, -S / 4)
    coarse = fine.at_scale(MM)
    assert coarse.gray.shape == gray.shape
    np.testing.assert_allclose(coarse.to_pixel(np.array([[10 * S, 20 * S]])), [[10, 20]], atol=1e-9)
