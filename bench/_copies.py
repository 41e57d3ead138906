"""Off-map views whose floor texture the map also holds: copies, not off-map.

The photographed textures hold cloned patches, so an "off-map" view can
show texture that also lies inside the surveyed area (the procedural
floors that repeat, laminate and stone, hold a second photograph beyond
the survey instead: ``datasets.synthetic.held_out``); a method that locates it there finds a real copy, not a false
place. Such views are found against the floor's truth, never against what a
method built: the floor under the off-map cut (cut from the rendered truth,
at the camera's scale, axis-aligned at the nearest quarter turn of the
view's heading) is correlated (zero-mean normalized cross-correlation) with
every place of the same size that lies wholly inside the mapped area (the
union of the survey frames at their true poses). A best correlation of at
least :data:`COPY_NCC` makes the view a copy.

The truth is known for datasets the benchmark records from a recipe
(``synthetic`` in the matrix, every suite floor) on a grid; elsewhere no
view is called a copy.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..datasets._atomic import atomic_path
from ._crops import Cut
from ._matrix import OFFMAP_SET, DatasetSpec
from ._truth import cut_centres_floor

#: Normalized correlation at which two patches show the same texture: a
#: re-photographed patch of the same floor (other light, noise, JPEG, a degree
#: of turn) still correlates above it, while unrelated texture of the same size
#: stays far below it (docs/benchmark.md, "Copies").
COPY_NCC = 0.8
#: The correlation compares the texture's detail: the gray floor less its
#: Gaussian blur of this sigma (pixels of the judged scale), so that the broad
#: grain of wood, which any two planks share, does not pass for a copy.
DETAIL_SIGMA_PX = 1.5
#: Copies are judged at this many camera pixels per pixel (a copy is a copy
#: at any scale; the search over the map costs the square less).
COARSER = 2
COPY_COLUMNS = ["set", "query", "crop", "copy", "copy_ncc"]


@dataclass(frozen=True)
class TruthFloor:
    """A floor's true texture: gray image, its scale and the floor position of pixel (0, 0)'s centre."""

    gray: np.ndarray
    mm_per_px: float
    x0_m: float
    y0_m: float

    def at_scale(self, mm_per_px: float) -> "TruthFloor":
        """The same floor resampled to ``mm_per_px`` (area averaging, pixel edges kept aligned)."""
        factor = self.mm_per_px / mm_per_px
        size = (max(1, round(self.gray.shape[1] * factor)), max(1, round(self.gray.shape[0] * factor)))
        gray = cv2.resize(self.gray, size, interpolation=cv2.INTER_AREA).astype(np.float32)
        gray -= cv2.GaussianBlur(gray, (0, 0), DETAIL_SIGMA_PX)
        shift = (mm_per_px - self.mm_per_px) / 2000.0       # pixel (0, 0) grows about the same edge
        return TruthFloor(gray, mm_per_px, self.x0_m + shift, self.y0_m + shift)

    def to_pixel(self, points_m: np.ndarray) -> np.ndarray:
        """Floor metres (N, 2) → image ``(column, row)``."""
        return (np.asarray(points_m, float) - (self.x0_m, self.y0_m)) * (1000.0 / self.mm_per_px)


def truth_floor(spec: DatasetSpec) -> TruthFloor | None:
    """The true floor of a dataset recorded from a grid recipe; None when it is not known."""
    recipe = spec.recipe()
    if not recipe or recipe.get("path", "grid") != "grid":
        return None
    from ..datasets.synthetic._camera import Camera
    from ..datasets.synthetic._dataset import dataset_truth

    floor, _ = dataset_truth(recipe.get("floor", "parquet"), Camera(), seed=int(recipe.get("seed", 0)),
                             floor_size_mm=recipe.get("floor_size_mm"))
    gray = cv2.cvtColor(floor.image, cv2.COLOR_BGR2GRAY)
    return TruthFloor(gray, floor.mm_per_px, floor.x0_m, floor.y0_m)


def mapped_mask(truth: TruthFloor, survey_poses: np.ndarray, frame_size: tuple[int, int],
                mm_per_px: float) -> np.ndarray:
    """uint8 mask (1 = mapped) over ``truth``: the union of the survey frames at their true poses."""
    mask = np.zeros(truth.gray.shape, np.uint8)
    height, width = frame_size
    half = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * ((width - 1) / 2, (height - 1) / 2)
    for x, y, yaw in np.asarray(survey_poses, float):
        if not math.isfinite(x + y + yaw):
            continue
        c, s = math.cos(yaw), math.sin(yaw)
        corners = (half @ np.array([[c, s], [-s, c]])) * (mm_per_px / 1000.0) + (x, y)
        cv2.fillConvexPoly(mask, np.round(truth.to_pixel(corners)).astype(np.int32), 1)
    return mask


def best_copy_ncc(truth: TruthFloor, mask: np.ndarray, centre_m: np.ndarray, shape: tuple[int, int]) -> float:
    """Best normalized correlation of the floor patch of ``shape`` (H, W) centred at ``centre_m`` with
    any place of that size wholly inside ``mask``; NaN when the patch is flat or leaves the floor."""
    height, width = shape
    cx, cy = truth.to_pixel(np.asarray(centre_m, float)[None])[0]
    x0, y0 = int(round(cx - (width - 1) / 2)), int(round(cy - (height - 1) / 2))
    rows, cols = truth.gray.shape
    if x0 < 0 or y0 < 0 or x0 + width > cols or y0 + height > rows:
        return math.nan
    patch = truth.gray[y0:y0 + height, x0:x0 + width]
    ys, xs = np.nonzero(mask)
    if patch.std() < 1e-3 or len(ys) == 0:
        return math.nan
    top, left = ys.min(), xs.min()
    area = truth.gray[top:ys.max() + 1, left:xs.max() + 1]
    if area.shape[0] < height or area.shape[1] < width:
        return math.nan
    ncc = cv2.matchTemplate(area, patch, cv2.TM_CCOEFF_NORMED)
    unmapped = cv2.integral((mask[top:ys.max() + 1, left:xs.max() + 1] == 0).astype(np.uint8))
    outside = (unmapped[height:, width:] - unmapped[:-height, width:] - unmapped[height:, :-width]
               + unmapped[:-height, :-width])
    valid = outside == 0
    # never the view itself: places overlapping its own patch are not another place
    oy, ox = y0 - top, x0 - left
    valid[max(0, oy - height + 1):max(0, oy + height), max(0, ox - width + 1):max(0, ox + width)] = False
    return float(ncc[valid].max()) if valid.any() else math.nan


def _quarter_turned(shape: tuple[int, int], yaw: float) -> tuple[int, int]:
    """``shape`` (H, W) as it lies on the floor at the nearest quarter turn of ``yaw``."""
    return shape[::-1] if abs(math.sin(yaw)) > abs(math.cos(yaw)) else shape


def offmap_copies(truth: TruthFloor, offmap, cuts: tuple[Cut, ...], survey_poses: np.ndarray,
                  survey_frame_size: tuple[int, int], survey_mm_per_px: float) -> pd.DataFrame:
    """Which off-map trials are copies: rows ``set, query, crop, copy, copy_ncc``.

    Parameters
    ----------
    truth : TruthFloor
        The floor's true texture.
    offmap : Session
        The off-map views (their poses are true).
    cuts : tuple of Cut
        The full crops the off-map views are located at.
    survey_poses : ndarray, shape (N, 3)
        Where the survey frames really were.
    survey_frame_size : (int, int)
        ``(H, W)`` of the survey frames.
    survey_mm_per_px : float
        Scale of the survey frames (copies are judged at :data:`COARSER` times it).
    """
    judged_mm = survey_mm_per_px * COARSER
    scaled = truth.at_scale(judged_mm)
    mask = mapped_mask(scaled, survey_poses, survey_frame_size, survey_mm_per_px)
    poses = offmap.poses_array()
    image_size = offmap.frames[0].image.shape[:2]
    ratio = offmap.mm_per_px / judged_mm
    rows = []
    for cut in cuts:
        centres = cut_centres_floor(poses, np.array(cut.centre_offset(image_size)), offmap.mm_per_px)
        size = tuple(max(2, round(n * ratio)) for n in cut.size)
        for query, (centre, pose) in enumerate(zip(centres, poses)):
            ncc = best_copy_ncc(scaled, mask, centre, _quarter_turned(size, pose[2]))
            rows.append((OFFMAP_SET, query, cut.crop, bool(ncc >= COPY_NCC), ncc))
    return pd.DataFrame(rows, columns=COPY_COLUMNS)


def cached_copies(folder: Path, spec: DatasetSpec, compute) -> pd.DataFrame | None:
    """The off-map copies of a dataset from ``folder/copies.csv`` when its identity (the recipe, the
    session files, the threshold) is unchanged, else ``compute()`` stored there; None when it gives None."""
    files = {str(p): [p.stat().st_size, p.stat().st_mtime_ns] for p in spec.paths() if p.exists()}
    identity = hashlib.sha1(json.dumps({"recipe": spec.recipe(), "files": files, "ncc": COPY_NCC},
                                       sort_keys=True, default=str).encode()).hexdigest()
    table, stamp = folder / "copies.csv", folder / "copies.json"
    try:
        if json.loads(stamp.read_text()).get("identity") == identity:
            return pd.read_csv(table, dtype={"set": str, "crop": str})
    except (OSError, ValueError):
        pass
    copies = compute()
    if copies is None:
        return None
    with atomic_path(table) as tmp:
        copies.to_csv(tmp, index=False, float_format="%.6g")
    with atomic_path(stamp) as tmp:
        tmp.write_text(json.dumps({"identity": identity}))
    return copies
