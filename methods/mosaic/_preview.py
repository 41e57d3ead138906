"""A picture of a ground map for people: the gray mosaic beside the feature mosaic.

Real features are stretched to gray; complex ones (I20-like) are shown with
their argument (orientation) as hue and their magnitude as brightness, as
the thesis's orientation figures are. Every survey frame's outline is drawn
faintly at its placement, so seams and mosaicing errors are easy to see.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..._pictures import save_png
from .._map import GroundMap
from ._compose import frame_transform, to_uint8

#: Outline colour (BGR) and opacity of the frame placements.
OUTLINE_BGR = (0, 200, 255)
OUTLINE_ALPHA = 0.35


def feature_picture(features: np.ndarray) -> np.ndarray:
    """BGR uint8 picture of a feature mosaic: gray for real, hue/value for complex features."""
    if not np.iscomplexobj(features):
        return cv2.cvtColor(to_uint8(features.astype(np.float32, copy=False)), cv2.COLOR_GRAY2BGR)
    magnitude = np.abs(features)
    covered = magnitude > 0
    top = float(np.percentile(magnitude[covered], 99)) if covered.any() else 1.0
    hue = ((np.angle(features) + np.pi) / (2 * np.pi) * 180.0) % 180.0   # OpenCV hue is 0..179
    value = np.clip(magnitude / (top or 1.0) * 255.0, 0, 255)
    hsv = np.dstack([hue, np.full(hue.shape, 255.0), value]).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)


def _draw_placements(picture: np.ndarray, gmap: GroundMap, step: int = 1) -> np.ndarray:
    """The frames' outlines on a picture of the map (shown every ``step``-th pixel)."""
    h, w = gmap.frame_size
    corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], float)
    overlay = picture.copy()
    for placement in gmap.placements[~np.isnan(gmap.placements[:, 0])]:
        m = frame_transform(placement, gmap.frame_size)
        outline = (corners @ m[:, :2].T + m[:, 2]) / step
        cv2.polylines(overlay, [np.rint(outline).astype(np.int32)], True, OUTLINE_BGR, 1, cv2.LINE_AA)
    return cv2.addWeighted(overlay, OUTLINE_ALPHA, picture, 1.0 - OUTLINE_ALPHA, 0.0)


def preview_image(gmap: GroundMap, *, max_side: int = 2400) -> np.ndarray:
    """The preview as a BGR uint8 array: gray mosaic | feature mosaic, outlines on both.

    A map several times larger than ``max_side`` is first read every
    ``step``-th pixel (a map in tiles a tile at a time), so the preview
    never holds the whole map.

    Parameters
    ----------
    gmap : GroundMap
    max_side : int, optional
        Longest side of the result in pixels; larger previews are shrunk.
    """
    rows, cols = gmap.shape
    step = max(1, int(max(rows, 2 * cols + 8) / max_side))
    gray = cv2.cvtColor(np.asarray(gmap.gray[::step, ::step]), cv2.COLOR_GRAY2BGR)
    gap = np.full((gray.shape[0], 8, 3), 255, np.uint8)
    both = np.hstack([_draw_placements(gray, gmap, step), gap,
                      _draw_placements(feature_picture(np.asarray(gmap.features[::step, ::step])), gmap, step)])
    scale = max_side / max(both.shape[:2])
    if scale < 1.0:
        both = cv2.resize(both, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return both


def save_preview(gmap: GroundMap, path_png: str | Path, *, max_side: int = 2400) -> Path:
    """Write :func:`preview_image` as a PNG file (atomically).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    return save_png(preview_image(gmap, max_side=max_side), path_png, "preview picture")
