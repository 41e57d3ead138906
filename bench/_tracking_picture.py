"""A picture of one tracked drive for people: the map, the true path, the vouched poses, the misses."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .._pictures import GREEN, MAGENTA, RED, WHITE, legend_strip, save_png

_TRUTH, _RIGHT, _MISSED, _WRONG = WHITE, GREEN, RED, MAGENTA


def _to_map(gmap, x_m: float, y_m: float) -> tuple[float, float]:
    """Map pixel of a floor position (the inverse of :meth:`GroundMap.to_floor`)."""
    m = gmap.floor_transform()
    return tuple(np.linalg.solve(m[:, :2], np.array([x_m, y_m]) - m[:, 2]))


def write_tracking_picture(path: Path, gmap, summary, truth: list, right: np.ndarray, *, title: str,
                           scale: float = 0.5) -> Path:
    """Draw the drive over the map's gray mosaic (at ``scale``): the true path (white, red where no
    right pose was vouched for), each confident right pose (green), each confident wrong one
    (magenta), and a legend; written as PNG to ``path``."""
    image = cv2.cvtColor(cv2.resize(gmap.gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA),
                         cv2.COLOR_GRAY2BGR)
    image = (image * 0.6).astype(np.uint8)
    points = [None if p is None else _to_map(gmap, p.x_m, p.y_m) for p in truth]
    for k in range(1, len(points)):
        a, b = points[k - 1], points[k]
        if a is None or b is None or np.hypot(b[0] - a[0], b[1] - a[1]) > 50:   # a kidnap: no line
            continue
        colour = _TRUTH if right[k] else _MISSED
        cv2.line(image, _px(a, scale), _px(b, scale), colour, 2 if colour == _MISSED else 1, cv2.LINE_AA)
    for step, ok in zip(summary.steps, right):
        if step.confident:
            cv2.circle(image, _px((step.estimate.x_px, step.estimate.y_px), scale), 1, _RIGHT if ok else _WRONG,
                       -1, cv2.LINE_AA)
    lines = [(title, _TRUTH), ("true path; red where no right pose was vouched for", _MISSED),
             ("confident poses within tolerance", _RIGHT), ("confident poses off by more", _WRONG)]
    legend = legend_strip(image.shape[1], lines, line_px=22, font_scale=0.5, left_px=10)
    return save_png(np.vstack([image, legend]), path, "tracking picture")


def _px(point, scale: float) -> tuple[int, int]:
    return int(round(point[0] * scale)), int(round(point[1] * scale))
