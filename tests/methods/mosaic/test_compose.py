"""Composing frames cut from a known floor at known placements gives that floor back.

Each frame is the floor seen through :func:`frame_transform` of its placement
(the pose contract: yaw turns the image's column axis towards floor +y), so a
correct compose reproduces the floor wherever a frame covers it, juxtaposed or
feathered, real or complex, turned or not.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from groundmap.methods.mosaic._compose import compose, feather_weights, frame_transform, shift_to_canvas, to_uint8
from support.textures import smooth_noise

FRAME = (40, 60)          # (h, w)
FLOOR = (150, 200)


def _floor(complex_: bool = False) -> np.ndarray:
    return smooth_noise(FLOOR, 11, sigma=4.0, complex_=complex_)


def _cut(floor: np.ndarray, placement) -> np.ndarray:
    """The frame a camera at ``placement`` sees: frame pixel (u, v) is floor pixel ``M · (u, v, 1)``."""
    m = frame_transform(np.asarray(placement, float), FRAME)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    if np.iscomplexobj(floor):
        parts = [cv2.warpAffine(np.ascontiguousarray(p), m, FRAME[::-1], flags=flags) for p in (floor.real, floor.imag)]
        return (parts[0] + 1j * parts[1]).astype(np.complex64)
    return cv2.warpAffine(floor, m, FRAME[::-1], flags=flags)


def test_frame_transform_puts_the_centre_at_the_placement_and_turns_the_column_axis():
    m = frame_transform(np.array([100.0, 50.0, np.pi / 2]), FRAME)
    centre = np.array([(FRAME[1] - 1) / 2, (FRAME[0] - 1) / 2, 1.0])
    assert m @ centre == pytest.approx([100.0, 50.0])
    step_u = m @ (centre + [1.0, 0.0, 0.0]) - m @ centre
    assert step_u == pytest.approx([0.0, 1.0], abs=1e-12)       # yaw 90°: +u is map +y


@pytest.mark.parametrize("complex_", [False, True])
def test_juxtaposed_whole_pixel_frames_rebuild_the_floor_exactly(complex_):
    floor = _floor(complex_)
    placements = np.array([[40.5, 30.5, 0.0], [80.5, 45.5, 0.0], [120.5, 60.5, 0.0], [np.nan, np.nan, np.nan]])
    frames = [_cut(floor, p) if not np.isnan(p[0]) else np.zeros(FRAME, floor.dtype) for p in placements]
    mosaic, coverage = compose(frames, placements, FLOOR)
    assert mosaic.dtype == floor.dtype
    covered = coverage > 0
    assert covered.sum() > 2 * FRAME[0] * FRAME[1]             # three frames, overlapping
    assert np.array_equal(mosaic[covered], floor[covered])
    assert set(np.unique(coverage)) == {0.0, 1.0} and not mosaic[~covered].any()
    top, left = 30.5 - (FRAME[0] - 1) / 2, 40.5 - (FRAME[1] - 1) / 2   # the first frame's corner
    assert covered[int(top), int(left)] and not covered[int(top) - 1, int(left)]


@pytest.mark.parametrize("yaw", [0.3, -1.2, np.pi / 2])
@pytest.mark.parametrize("mode", ["juxtapose", "feather"])
def test_turned_frames_at_fractional_places_rebuild_the_floor(yaw, mode):
    floor = _floor()
    placements = np.array([[80.3, 70.7, yaw], [105.6, 80.2, yaw + 0.2]])
    frames = [_cut(floor, p) for p in placements]
    mosaic, coverage = compose(frames, placements, FLOOR, mode=mode)
    inside = cv2.erode((coverage > 0).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0   # off the seams' border
    error = np.abs(mosaic[inside] - floor[inside]) / np.ptp(floor)
    assert inside.sum() > FRAME[0] * FRAME[1]
    assert np.percentile(error, 99) < 0.01                     # two bilinear resamplings of a smooth floor
    # Juxtaposed, the last frame's one-pixel border (sampled half outside the frame) overwrites
    # the frame below it where it lies inside that one: a thin seam; feathering gives it no weight.
    assert error.max() < (0.05 if mode == "feather" else 0.15)


def test_feathering_averages_overlaps_with_weights_falling_to_the_borders():
    flat = [np.full(FRAME, 1.0, np.float32), np.full(FRAME, 3.0, np.float32)]
    placements = np.array([[40.5, 30.5, 0.0], [60.5, 30.5, 0.0]])   # overlap 40 columns
    mosaic, coverage = compose(flat, placements, (80, 110), mode="feather")
    row = 30
    overlap = mosaic[row, 31:70]
    assert np.all(np.diff(overlap) >= -1e-6)                   # from the first frame's value to the second's
    assert mosaic[row, 15] == pytest.approx(1.0) and mosaic[row, 85] == pytest.approx(3.0)
    assert 1.0 < mosaic[row, 50] < 3.0
    assert coverage[row, 11] < coverage[row, 30]                # weights smaller at a frame's border


def test_feather_weights_are_the_distance_to_the_nearest_pixel_outside():
    inside = np.zeros((9, 9), bool)
    inside[2:7, 2:7] = True
    weights = feather_weights(inside)
    assert weights[4, 4] == pytest.approx(3.0, abs=0.1) and weights[2, 4] == pytest.approx(1.0, abs=0.1)
    assert not weights[~inside].any()


def test_custom_weights_decide_which_pixels_a_frame_paints():
    floor = _floor()
    placement = np.array([[100.5, 75.5, 0.0]])
    weights = np.zeros(FRAME, np.float32)
    weights[:, :FRAME[1] // 2] = 1.0                           # only the left half is real
    mosaic, coverage = compose([_cut(floor, placement[0])], placement, FLOOR, weights=[weights])
    assert (coverage > 0).sum() == FRAME[0] * FRAME[1] // 2


def test_shift_to_canvas_holds_every_frame_with_its_margin():
    placements = np.array([[-30.0, 10.0, 0.4], [50.0, -20.0, -1.0], [np.nan, np.nan, np.nan]])
    shifted, shape = shift_to_canvas(placements, FRAME, margin=3)
    assert np.isnan(shifted[2]).all()
    corners = np.array([[0, 0, 1], [FRAME[1] - 1, 0, 1], [0, FRAME[0] - 1, 1], [FRAME[1] - 1, FRAME[0] - 1, 1]], float)
    points = np.vstack([corners @ frame_transform(p, FRAME).T for p in shifted[:2]])
    assert points.min(axis=0) == pytest.approx([3.0, 3.0], abs=1.0)
    assert np.all(points.max(axis=0) <= np.array(shape[::-1]) - 3)
    assert np.allclose(shifted[:2, :2] - placements[:2, :2], shifted[0, :2] - placements[0, :2])  # one translation


def test_compose_refuses_an_unknown_mode():
    with pytest.raises(ValueError, match="juxtapose"):
        compose([np.zeros(FRAME, np.float32)], np.zeros((1, 3)), FLOOR, mode="blend")


def test_to_uint8_stretches_covered_pixels_and_blanks_the_rest():
    image = np.linspace(-5.0, 5.0, 100, dtype=np.float32).reshape(10, 10)
    coverage = np.ones_like(image)
    coverage[0] = 0
    out = to_uint8(image, coverage)
    assert out.dtype == np.uint8 and not out[0].any()
    assert out[1, 0] == 0 and out[-1, -1] == 255 and np.all(np.diff(out[1:].ravel().astype(int)) >= 0)
    assert not to_uint8(image, np.zeros_like(image)).any()


def test_a_map_is_the_same_whatever_threads_opencv_has():
    """Frames are warped on threads: OpenCV splitting each warp over its own pool as well rounded a few
    LoG-map pixels differently from one build to the next (3 pixels of this survey, by 3e-5)."""
    from groundmap import methods
    from support.surveys import make_survey

    survey = make_survey(columns=3, stops=5, seed=0).session
    method = methods.get("log_global")
    previous = cv2.getNumThreads()
    try:
        cv2.setNumThreads(2)
        pooled = np.asarray(method.build_map(survey).features)
        cv2.setNumThreads(1)
        single = np.asarray(method.build_map(survey).features)
    finally:
        cv2.setNumThreads(previous)
    assert np.array_equal(pooled, single, equal_nan=True)
