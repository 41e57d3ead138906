"""Where a free-path survey saw the floor, and queries at any heading inside and outside it.

A grid survey's footprint is a rectangle; a drive's is the union of its
frames' turned views. :class:`Coverage` rasterises that union (5 mm cells)
so that a query can be kept wholly inside it (it sees only surveyed floor)
or wholly outside it (an off-map query, a null for localization).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ...errors import UserError
from .._session import Pose
from ._camera import Camera
from ._geometry import Box, view_corners

#: Raster cell of the coverage (mm): finer than the 10 mm margins it tests.
CELL_MM = 5.0
_TRIES_PER_QUERY = 2000


class Coverage:
    """The union of a set of views on a floor box, rasterised.

    Parameters
    ----------
    poses : iterable of Pose
        True poses of the survey's frames.
    camera : Camera
    floor_box : (x_min, y_min, x_max, y_max)
        The rendered floor (m); views must lie on it.
    """

    def __init__(self, poses, camera: Camera, floor_box: Box):
        self.camera, self.floor_box = camera, floor_box
        self._cell = CELL_MM / 1000.0
        width = int(math.ceil((floor_box[2] - floor_box[0]) / self._cell))
        height = int(math.ceil((floor_box[3] - floor_box[1]) / self._cell))
        self.mask = np.zeros((height, width), np.uint8)
        for pose in poses:
            cv2.fillConvexPoly(self.mask, self._cells(view_corners(camera, pose)), 1)

    def _cells(self, corners: np.ndarray) -> np.ndarray:
        return np.round((corners - np.array(self.floor_box[:2])) / self._cell).astype(np.int32)

    def grown(self, margin_mm: float) -> np.ndarray:
        """The mask dilated (margin > 0) or eroded (margin < 0) by ``|margin_mm|``."""
        cells = int(round(abs(margin_mm) / CELL_MM))
        if cells == 0:
            return self.mask
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * cells + 1, 2 * cells + 1))
        return (cv2.dilate if margin_mm > 0 else cv2.erode)(self.mask, kernel, borderValue=0)

    def _view_cells(self, pose: Pose, scale: float) -> tuple[np.ndarray, tuple[slice, slice]] | None:
        cells = self._cells(view_corners(self.camera, pose, scale))
        x0, y0 = cells.min(axis=0)
        x1, y1 = cells.max(axis=0) + 1
        if x0 < 0 or y0 < 0 or x1 > self.mask.shape[1] or y1 > self.mask.shape[0]:
            return None
        local = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(local, cells - (x0, y0), 1)
        return local.astype(bool), (slice(y0, y1), slice(x0, x1))

    def inside(self, pose: Pose, scale: float = 1.0, *, margin_mm: float = 10.0,
               grown: np.ndarray | None = None) -> bool:
        """Whether the view at ``pose`` lies ``margin_mm`` inside the covered floor."""
        view = self._view_cells(pose, scale)
        area = self.grown(-margin_mm) if grown is None else grown
        return view is not None and bool(area[view[1]][view[0]].all())

    def outside(self, pose: Pose, scale: float = 1.0, *, gap_mm: float = 20.0, edge_mm: float = 8.0,
                grown: np.ndarray | None = None) -> bool:
        """Whether the view stays ``gap_mm`` off the covered floor and ``edge_mm`` inside the floor."""
        corners = view_corners(self.camera, pose, scale)
        edge = edge_mm / 1000.0
        x0, y0, x1, y1 = self.floor_box
        if (corners[:, 0].min() < x0 + edge or corners[:, 1].min() < y0 + edge
                or corners[:, 0].max() > x1 - edge or corners[:, 1].max() > y1 - edge):
            return False
        view = self._view_cells(pose, scale)
        area = self.grown(gap_mm) if grown is None else grown
        return view is not None and not area[view[1]][view[0]].any()


def _scales(rng: np.random.Generator, count: int, scale_pct: float) -> np.ndarray:
    sigma = scale_pct / 100.0
    return 1.0 + (np.clip(rng.normal(0.0, sigma, count), -3 * sigma, 3 * sigma) if sigma else np.zeros(count))


def free_query_poses(coverage: Coverage, *, seed: int, count: int, lanes: list[dict] | None = None,
                     band_mm: float = 15.0, scale_pct: float = 1.0,
                     inside_margin_mm: float = 10.0) -> tuple[list[Pose], np.ndarray, list[str]]:
    """Queries at a heading uniform in [−180°, 180°), each view wholly inside the covered floor.

    With ``lanes`` (a serpentine), the first half lie within ``band_mm`` of a
    lane's centre line and the second half within ``band_mm`` of the
    midline between two lanes (the thesis's within/between columns, for
    lanes); otherwise anywhere on the covered floor.

    Returns
    -------
    poses : list of Pose
    scales : ndarray
    where : list of str
        ``"on-lane"``, ``"between-lanes"`` or ``"free"`` per query.
    """
    rng = np.random.default_rng([seed, 21])
    scales = _scales(rng, count, scale_pct)
    grown = coverage.grown(-inside_margin_mm)
    ys, xs = np.nonzero(grown)
    if not len(xs):
        raise UserError("the survey covers no floor a query view fits in")
    cell, (bx, by) = coverage._cell, coverage.floor_box[:2]
    box = (bx + xs.min() * cell, by + ys.min() * cell, bx + (xs.max() + 1) * cell, by + (ys.max() + 1) * cell)
    lines = {}
    if lanes and len(lanes) > 1:
        centres = np.array(sorted(lane["y_m"] for lane in lanes))
        lines = {"on-lane": centres, "between-lanes": (centres[:-1] + centres[1:]) / 2}
    poses, where = [], []
    for k in range(count):
        kind = ("on-lane" if k < count // 2 else "between-lanes") if lines else "free"
        for _ in range(_TRIES_PER_QUERY):
            if lines:
                y = float(rng.choice(lines[kind]) + rng.uniform(-band_mm, band_mm) / 1000.0)
            else:
                y = float(rng.uniform(box[1], box[3]))
            pose = Pose(float(rng.uniform(box[0], box[2])), y, float(rng.uniform(-math.pi, math.pi)))
            if coverage.inside(pose, float(scales[k]), grown=grown):
                break
        else:
            raise UserError(f"found no place for query {k} ({kind}) inside the survey's coverage; "
                            "survey a larger area")
        poses.append(pose)
        where.append(kind)
    return poses, scales, where


def free_offmap_poses(coverage: Coverage, *, seed: int, count: int, scale_pct: float = 1.0,
                      gap_mm: float = 20.0) -> tuple[list[Pose], np.ndarray]:
    """Views at any heading on the floor that see none of the survey (``gap_mm`` off its coverage)."""
    rng = np.random.default_rng([seed, 22])
    scales = _scales(rng, count, scale_pct)
    grown = coverage.grown(gap_mm)
    x0, y0, x1, y1 = coverage.floor_box
    poses = []
    for k in range(count):
        for _ in range(_TRIES_PER_QUERY * 5):
            pose = Pose(float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(rng.uniform(-math.pi, math.pi)))
            if coverage.outside(pose, float(scales[k]), gap_mm=gap_mm, grown=grown):
                break
        else:
            raise UserError(f"the floor {tuple(round(v, 3) for v in coverage.floor_box)} m has no room for "
                            "off-map views; render it with datasets.synthetic.geometry.floor_extent_around")
        poses.append(pose)
    return poses, scales
