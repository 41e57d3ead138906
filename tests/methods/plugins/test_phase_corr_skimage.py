"""The phase_corr baseline against scikit-image: its photographs as floors, its registration as the reference.

``skimage.data.gravel()`` and ``grass()`` are small real textures (512²
photographs). A survey is cut from one on a grid at known positions, a query
at a planted sub-pixel position; the baseline must find it, and
``skimage.registration.phase_cross_correlation`` (an independent
implementation of the same idea, with upsampled sub-pixel refinement)
must agree with where the baseline put it.
"""

import cv2
import numpy as np
import pytest
from skimage import data
from skimage.registration import phase_cross_correlation

from groundmap import methods
from groundmap.datasets import Frame, Pose, Session

FRAME = (120, 160)
QUERY = (60, 80)
MM_PER_PX = 1.25


def _survey(texture: np.ndarray) -> tuple[Session, tuple[float, float]]:
    """3 columns × 4 stops of 120×160 frames; returns the session and frame 0's texture centre."""
    h, w = FRAME
    s = MM_PER_PX / 1000
    frames = []
    for column in range(3):
        for stop in range(4):
            x, y = 20 + column * 110, 20 + stop * 60
            image = cv2.cvtColor(texture[y:y + h, x:x + w], cv2.COLOR_GRAY2BGR)
            frames.append(Frame(len(frames), (len(frames) + 1) * 10**8, image,
                                Pose((x + (w - 1) / 2) * s, (y + (h - 1) / 2) * s, 0.0)))
    return Session(frames, MM_PER_PX, "survey", {}), (20 + (w - 1) / 2, 20 + (h - 1) / 2)


@pytest.fixture(scope="module", params=["gravel", "grass"])
def mapped(request):
    texture = getattr(data, request.param)()
    survey, first_centre = _survey(texture)
    method = methods.get("phase_corr")
    gmap = method.build_map(survey)
    offset = gmap.placements[0, :2] - np.array(first_centre)      # texture px -> map px
    return texture, method, gmap, offset


@pytest.mark.parametrize("top_left", [(173.4, 151.7), (61.25, 40.6), (260.8, 205.3)])
def test_phase_corr_finds_a_planted_query_where_skimage_registers_it(mapped, top_left):
    texture, method, gmap, offset = mapped
    h, w = QUERY
    shift = np.array([[1, 0, top_left[0]], [0, 1, top_left[1]]], float)
    query = cv2.warpAffine(texture, shift, (w, h), flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)
    est = method.locate(gmap, cv2.cvtColor(query, cv2.COLOR_GRAY2BGR))
    truth = np.array(top_left) + ((w - 1) / 2, (h - 1) / 2) + offset
    assert est.located
    assert np.hypot(est.x_px - truth[0], est.y_px - truth[1]) < 0.6
    # skimage's registration of the query against the map window at the baseline's integer placement
    left, top = est.x_px - (w - 1) / 2, est.y_px - (h - 1) / 2
    x0, y0 = int(round(left)), int(round(top))
    window = gmap.gray[y0:y0 + h, x0:x0 + w].astype(float)
    (dy, dx), _, _ = phase_cross_correlation(window, query.astype(float), upsample_factor=20)
    assert abs((left - x0) - dx) < 0.35 and abs((top - y0) - dy) < 0.35
