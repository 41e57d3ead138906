"""The map preview shows the gray mosaic beside the features, orientation as hue, frames outlined."""

import cv2
import numpy as np

from groundmap.methods import GroundMap
from groundmap.methods.mosaic._preview import feature_picture, preview_image, save_preview


def _map(features):
    h, w = features.shape
    return GroundMap(features=features, gray=np.full((h, w), 100, np.uint8),
                     placements=np.array([[39.5, 29.5, 0.0], [np.nan, np.nan, np.nan]]),
                     frame_poses=np.zeros((2, 3)), frame_size=(40, 60), mm_per_px=1.25, method="demo")


def test_complex_features_show_orientation_as_hue_and_magnitude_as_value():
    features = np.zeros((20, 40), np.complex64)
    features[:, :10] = 1.0                  # arg 0
    features[:, 10:20] = 1j                 # arg π/2: another hue
    features[:, 20:30] = 0.5j               # same hue, half as bright
    hsv = cv2.cvtColor(feature_picture(features), cv2.COLOR_BGR2HSV).astype(int)
    assert abs(hsv[5, 5, 0] - hsv[5, 15, 0]) > 30
    assert abs(hsv[5, 15, 0] - hsv[5, 25, 0]) <= 2
    assert hsv[5, 15, 2] > 1.6 * hsv[5, 25, 2]
    assert hsv[5, 35, 2] == 0               # no feature: black


def test_preview_puts_gray_and_features_side_by_side_with_outlines(tmp_path):
    features = np.random.default_rng(0).random((60, 90)).astype(np.float32)
    gmap = _map(features)
    picture = preview_image(gmap)
    assert picture.shape == (60, 2 * 90 + 8, 3)
    # The frame (top-left at (10, 10), 60 wide, 40 tall) is outlined on the gray mosaic.
    assert tuple(picture[10, 30]) != (100, 100, 100) and tuple(picture[30, 30]) == (100, 100, 100)
    assert tuple(picture[49, 69]) != (100, 100, 100)
    path = save_preview(gmap, tmp_path / "p.png")
    np.testing.assert_array_equal(cv2.imread(str(path)), picture)
    assert preview_image(gmap, max_side=50).shape[1] == 50
