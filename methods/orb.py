"""ORB keypoints as a feature-matching baseline (not in the thesis).

Map: the survey mosaiced as the ``gray17`` map is (gray values normalized,
every stop, Schwartz-score pair matching, frames juxtaposed), and ORB
keypoints detected on the resulting uint8 gray mosaic; their positions,
angles, sizes and descriptors are saved with the map. The gray-normalized
mosaic is chosen because its pair matching is the most robust of the thesis's
at small overlaps, and ORB then sees the raw gray values a query has.

Locate: ORB keypoints of the query (its border reflected so keypoints near
the edge still get a descriptor), each matched to its two nearest map
descriptors by Hamming distance, kept when the nearest is clearly nearer
(Lowe's ratio test), and a similarity (rotation, uniform scale, translation)
fitted by RANSAC. The query's centre goes through that similarity; its
rotation is the yaw. Too few inliers, or a scale far from 1 (the camera's
height is fixed), means no place is claimed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from datasets.errors import UserError

from .estimate import Estimate
from .features import normalize_gray
from .groundmap import GroundMap
from .mosaic_common import MosaicResult, frame_transform
from .mosaic_method import MosaicConfig, MosaicMethod, tracking_prior
from .registry import register


@dataclass(frozen=True)
class OrbConfig(MosaicConfig):
    """ORB detection, matching and the similarity fit.

    Attributes
    ----------
    map_keypoints, query_keypoints : int
        Most keypoints kept on the map and on a query (strongest first).
    scale_factor : float
        Pyramid scale step of the ORB detector.
    levels : int
        Pyramid levels.
    patch_size : int
        Side (px) of the patch a descriptor samples; also the detector's
        border.
    fast_threshold : int
        FAST corner threshold (gray levels).
    ratio : float
        Lowe's ratio test: keep a match when its Hamming distance is below
        ``ratio`` times the second nearest.
    ransac_px : float
        RANSAC inlier threshold (map px).
    min_inliers : int
        Fewest RANSAC inliers to claim a place.
    max_scale_change : float
        Largest accepted ``|scale − 1|`` of the fitted similarity.
    seed : int
        Seed of OpenCV's random generator for RANSAC (deterministic answers).
    """

    map_keypoints: int = 20000
    query_keypoints: int = 2000
    scale_factor: float = 1.2
    levels: int = 8
    patch_size: int = 31
    fast_threshold: int = 10
    ratio: float = 0.8
    ransac_px: float = 3.0
    min_inliers: int = 8
    max_scale_change: float = 0.2
    seed: int = 0

    def __post_init__(self):
        super().__post_init__()
        for name in ("map_keypoints", "query_keypoints", "levels", "patch_size", "min_inliers"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise UserError(f"{name}={value!r}: need a whole number >= 1")
        if self.min_inliers < 3:
            raise UserError(f"min_inliers={self.min_inliers}: a similarity needs at least 3 inliers")
        if not self.scale_factor > 1.0:
            raise UserError(f"scale_factor={self.scale_factor}: need a pyramid step > 1")
        if not 0.0 < self.ratio <= 1.0:
            raise UserError(f"ratio={self.ratio}: need a ratio-test threshold in (0, 1]")
        if not (self.ransac_px > 0 and self.max_scale_change > 0):
            raise UserError("ransac_px and max_scale_change must be > 0")


def _covered(placements: np.ndarray, frame_size: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    """uint8 mask (255) of the map pixels some frame covers."""
    ones = np.full(frame_size, 255, np.uint8)
    mask = np.zeros(shape, np.uint8)
    for placement in placements[~np.isnan(placements[:, 0])]:
        mask |= cv2.warpAffine(ones, frame_transform(placement, frame_size), shape[::-1],
                               flags=cv2.INTER_NEAREST)
    return mask


@register
class Orb(MosaicMethod):
    name = "orb"
    description = "ORB keypoints of the gray mosaic; Hamming ratio-test matches, RANSAC similarity"
    Config = OrbConfig

    def features(self, gray):
        return normalize_gray(gray)

    def _detector(self, keypoints: int) -> cv2.ORB:
        c = self.config
        return cv2.ORB_create(nfeatures=keypoints, scaleFactor=c.scale_factor, nlevels=c.levels,
                              edgeThreshold=c.patch_size, patchSize=c.patch_size,
                              fastThreshold=c.fast_threshold)

    def _detect(self, image: np.ndarray, mask: np.ndarray, keypoints: int):
        """Keypoints ``(xy, angle, size)`` and descriptors, the image's border reflected beforehand."""
        pad = self.config.patch_size
        padded = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_REFLECT)
        padded_mask = cv2.copyMakeBorder(mask, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
        found, descriptors = self._detector(keypoints).detectAndCompute(padded, padded_mask)
        if descriptors is None or not found:
            return np.zeros((0, 2), np.float32), np.zeros(0, np.float32), np.zeros(0, np.float32), \
                np.zeros((0, 32), np.uint8)
        xy = np.array([k.pt for k in found], np.float32) - pad
        angle = np.array([k.angle for k in found], np.float32)
        size = np.array([k.size for k in found], np.float32)
        return xy, angle, size, descriptors

    def map_extras(self, result: MosaicResult, frame_size: tuple[int, int]) -> dict:
        mask = _covered(result.placements, frame_size, result.gray.shape)
        xy, angle, size, descriptors = self._detect(result.gray, mask, self.config.map_keypoints)
        return {"orb_xy": xy, "orb_angle": angle, "orb_size": size, "orb_descriptors": descriptors}

    def _map_keypoints(self, gmap: GroundMap, window):
        """Map keypoint positions and descriptors, those inside ``window = (x0, y0, x1, y1)`` if given."""
        xy, descriptors = gmap.extras["orb_xy"], gmap.extras["orb_descriptors"]
        if window is None:
            return xy, descriptors
        x0, y0, x1, y1 = window
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        return xy[inside], descriptors[inside]

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None) -> Estimate:
        self.check_map(gmap)
        if "orb_descriptors" not in gmap.extras:
            raise UserError("map has no ORB keypoints; rebuild it with `groundmap map build --method orb`")
        gray = self.query_gray(image)
        if gray is None or gray.shape[0] > gmap.shape[0] or gray.shape[1] > gmap.shape[1]:
            return Estimate.not_located()
        h, w = gray.shape
        c = self.config
        window = _footprint_window(near, radius_px, (h, w))
        map_xy, map_descriptors = self._map_keypoints(gmap, window)
        query = np.clip(np.rint(gray), 0, 255).astype(np.uint8)
        xy, _, _, descriptors = self._detect(query, np.full(query.shape, 255, np.uint8), c.query_keypoints)
        if len(descriptors) < c.min_inliers or len(map_descriptors) < 2:
            return Estimate.not_located()
        pairs = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(descriptors, map_descriptors, k=2)
        good = [m for m, n in (p for p in pairs if len(p) == 2) if m.distance < c.ratio * n.distance]
        if len(good) < c.min_inliers:
            return Estimate.not_located()
        src = xy[[m.queryIdx for m in good]]
        dst = map_xy[[m.trainIdx for m in good]]
        cv2.setRNGSeed(c.seed)
        transform, inliers = cv2.estimateAffinePartial2D(src, dst, method=cv2.RANSAC,
                                                         ransacReprojThreshold=c.ransac_px,
                                                         maxIters=2000, confidence=0.995)
        count = int(inliers.sum()) if inliers is not None else 0
        score = count / len(good)
        if transform is None or count < c.min_inliers:
            return Estimate.not_located(score)
        scale = math.hypot(transform[0, 0], transform[1, 0])
        if abs(scale - 1.0) > c.max_scale_change:
            return Estimate.not_located(score)
        x, y = transform @ np.array([(w - 1) / 2.0, (h - 1) / 2.0, 1.0])
        prior = tracking_prior(near, radius_px)
        if prior is not None and max(abs(x - prior[0]), abs(y - prior[1])) > prior[2]:
            return Estimate.not_located(score)  # the query is elsewhere, outside the tracking window
        yaw = math.atan2(transform[1, 0], transform[0, 0])
        confidence = count / (count + c.min_inliers)
        return Estimate(float(x), float(y), yaw, score, confidence, True)


def _footprint_window(near, radius_px, query_shape):
    """Map area ``(x0, y0, x1, y1)`` a query centred within ``radius_px`` of ``near`` can cover."""
    prior = tracking_prior(near, radius_px)
    if prior is None:
        return None
    cx, cy, radius = prior
    h, w = query_shape
    reach = radius + math.hypot(w, h) / 2.0
    return cx - reach, cy - reach, cx + reach, cy + reach
