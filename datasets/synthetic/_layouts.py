"""How planks are laid: herringbone parquet and strip (brick-bond) boards.

A layout is a list of rectangles in floor-image millimetres (origin at the
centre of the image's pixel (0, 0), x right, y down). Rasterising it gives
every floor pixel the index of its plank and its position inside the plank,
which is all the texture and joint rendering needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class PlankLayout:
    """Rectangular planks: centre, direction of the long side, length and width (mm).

    Attributes
    ----------
    cx, cy : numpy.ndarray
        Plank centres in floor-image millimetres.
    angle : numpy.ndarray
        Direction of each plank's long side (radians, from +x towards +y).
    length, width : float
        Plank size in millimetres (all planks of a layout are alike).
    """

    cx: np.ndarray
    cy: np.ndarray
    angle: np.ndarray
    length: float
    width: float

    def __len__(self) -> int:
        return len(self.cx)

    def corners(self) -> np.ndarray:
        """(N, 4, 2) plank corners in millimetres."""
        c, s = np.cos(self.angle), np.sin(self.angle)
        half_l, half_w = self.length / 2.0, self.width / 2.0
        offsets = np.array([(-half_l, -half_w), (half_l, -half_w), (half_l, half_w), (-half_l, half_w)])
        x = self.cx[:, None] + offsets[None, :, 0] * c[:, None] - offsets[None, :, 1] * s[:, None]
        y = self.cy[:, None] + offsets[None, :, 0] * s[:, None] + offsets[None, :, 1] * c[:, None]
        return np.stack([x, y], axis=-1)

    def select(self, keep: np.ndarray) -> "PlankLayout":
        return PlankLayout(self.cx[keep], self.cy[keep], self.angle[keep], self.length, self.width)


def _visible(layout: PlankLayout, width_mm: float, height_mm: float) -> PlankLayout:
    """Keep the planks that reach into the ``width_mm`` × ``height_mm`` floor."""
    corners = layout.corners()
    keep = ((corners[..., 0].max(axis=1) >= 0) & (corners[..., 0].min(axis=1) <= width_mm)
            & (corners[..., 1].max(axis=1) >= 0) & (corners[..., 1].min(axis=1) <= height_mm))
    return layout.select(keep)


def herringbone(width_mm: float, height_mm: float, *, plank_length_mm: float = 350.0,
                plank_width_mm: float = 70.0, rng: np.random.Generator) -> PlankLayout:
    """Classic herringbone: planks at ±45°, zig-zag rows running along floor y.

    In a frame (s, t) rotated by 45° and measured in plank widths, with
    k = length / width, the planks of step n are the horizontal
    ``[n, n+k] × [n, n+1]`` and the vertical ``[n, n+1] × [n+1, n+1+k]``; the
    staircase repeats by m·(k, −k). k must be a whole number for the planks
    to close without gaps.
    """
    k = plank_length_mm / plank_width_mm
    if abs(k - round(k)) > 1e-9:
        raise ValueError(f"herringbone needs length/width to be whole, got {plank_length_mm}/{plank_width_mm}")
    k = round(k)
    unit = plank_width_mm
    shift = rng.uniform(0.0, 2.0 * k, size=2)
    reach = (width_mm + height_mm) / unit / math.sqrt(2.0) + 2 * k + 4
    n = np.arange(-math.ceil(reach) - 2 * k, math.ceil(reach) + 2 * k)
    m = np.arange(-math.ceil(reach / k) - 2, math.ceil(reach / k) + 3)
    n, m = (g.ravel() for g in np.meshgrid(n, m))
    s_h, t_h = n + m * k + k / 2.0, n - m * k + 0.5
    s_v, t_v = n + m * k + 0.5, n - m * k + 1 + k / 2.0
    s = np.concatenate([s_h, s_v]) + shift[0]
    t = np.concatenate([t_h, t_v]) + shift[1]
    angle = np.concatenate([np.full(n.size, math.pi / 4), np.full(n.size, 3 * math.pi / 4)])
    cx = (s - t) * unit / math.sqrt(2.0)
    cy = (s + t) * unit / math.sqrt(2.0)
    return _visible(PlankLayout(cx, cy, angle, float(plank_length_mm), float(plank_width_mm)),
                    width_mm, height_mm)


def strips(width_mm: float, height_mm: float, *, plank_length_mm: float = 1285.0,
           plank_width_mm: float = 192.0, min_offset_mm: float = 300.0,
           rng: np.random.Generator) -> PlankLayout:
    """Boards along floor x in rows, each row's joints offset from the last (brick bond).

    Fitters keep the end joints of neighbouring rows at least
    ``min_offset_mm`` apart, so each row's offset moves on by a random amount
    between that and ``length − min_offset_mm``.
    """
    rows = math.ceil(height_mm / plank_width_mm) + 2
    phase = rng.uniform(0.0, plank_width_mm)
    offsets = np.cumsum(rng.uniform(min_offset_mm, plank_length_mm - min_offset_mm, size=rows))
    offsets = np.mod(offsets, plank_length_mm)
    per_row = math.ceil(width_mm / plank_length_mm) + 2
    row = np.repeat(np.arange(rows), per_row)
    j = np.tile(np.arange(per_row), rows)
    cx = offsets[row] + (j - 1) * plank_length_mm + plank_length_mm / 2.0
    cy = (row - 1) * plank_width_mm + phase
    layout = PlankLayout(cx.astype(float), cy.astype(float), np.zeros(row.size), float(plank_length_mm),
                         float(plank_width_mm))
    return _visible(layout, width_mm, height_mm)


def rasterize(layout: PlankLayout, shape: tuple[int, int], mm_per_px: float, *, row0: int = 0,
              floor_rows: int | None = None) -> np.ndarray:
    """int32 image of plank indices (−1 where no plank lies) for ``shape`` pixels of the floor.

    ``row0`` is the floor row of the image's first row and ``floor_rows``
    the floor's height, so that a large floor can be rasterised a strip at a
    time with the labels of the whole image. OpenCV's fill of a polygon cut
    by the image's edge differs by a pixel here and there from the same
    polygon drawn whole, so a strip is drawn with as many rows above and
    below it as a plank spans (up to the floor's edges, where the whole
    image cuts the planks too), and the planks in the same order, shifted
    by whole pixels.
    """
    corners = np.round(layout.corners() / mm_per_px * 16).astype(np.int32)  # 4 fractional bits
    top_px, bottom_px = corners[..., 1].min(axis=1) // 16, corners[..., 1].max(axis=1) // 16 + 1
    reach = int((bottom_px - top_px).max(initial=0)) + 2
    first = max(0, row0 - reach)
    last = min(row0 + shape[0] if floor_rows is None else floor_rows, row0 + shape[0] + reach)
    drawn = np.flatnonzero((bottom_px >= row0) & (top_px < row0 + shape[0]))
    corners[..., 1] -= 16 * first
    labels = np.full((last - first, shape[1]), -1, dtype=np.int32)
    for index in drawn:
        cv2.fillPoly(labels, [corners[index]], int(index), lineType=cv2.LINE_8, shift=4)
    return labels[row0 - first:row0 - first + shape[0]]


def local_coordinates(layout: PlankLayout, labels: np.ndarray, mm_per_px: float, *,
                      row0: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Position (mm) of every pixel along and across its plank, from the plank centre.

    ``labels`` are :func:`rasterize`'s, of a strip starting at floor row ``row0``.

    Returns
    -------
    along, across : numpy.ndarray
        float32 images; pixels of no plank (label −1) get the values of plank 0.
    """
    rows, cols = labels.shape
    index = labels.clip(0)
    cos_l = np.cos(layout.angle).astype(np.float32)[index]
    sin_l = np.sin(layout.angle).astype(np.float32)[index]
    dx = np.arange(cols, dtype=np.float32)[None, :] * mm_per_px - layout.cx.astype(np.float32)[index]
    dy = np.arange(row0, row0 + rows, dtype=np.float32)[:, None] * mm_per_px - layout.cy.astype(np.float32)[index]
    along = dx * cos_l + dy * sin_l
    across = dy * cos_l - dx * sin_l
    return along, across
