"""An example groundmap method: a mean-of-frames mosaic, located by normalized correlation.

The map places every survey frame where its recorded pose says and averages
the overlaps; a query is found at the best zero-mean normalized correlation
(the Schwartz score of mean-free images) over the whole map.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from groundmap.methods import Estimate, GroundMap, Method, locate_field


def to_gray(image: np.ndarray) -> np.ndarray:
    """float32 gray from a uint8 gray or BGR image."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return image.astype(np.float32)


@dataclass(frozen=True)
class MeanConfig:
    """Options of :class:`MeanMosaicNCC`.

    Attributes
    ----------
    min_score : float
        Below this best score the query is reported as not located. Only
        locating reads it (``locate_field``), so changing it needs no new map.
    """

    min_score: float = locate_field(0.5)


class MeanMosaicNCC(Method):
    """Mean mosaic placed by recorded poses; brute-force normalized correlation."""

    name = "example_mean"
    description = "mean-of-frames mosaic at the recorded poses, zero-mean normalized correlation"
    Config = MeanConfig

    def build_map(self, survey, **build) -> GroundMap:   # one array in memory: no tiles, no cluster work
        h, w = survey.frames[0].image.shape[:2]
        poses = survey.poses_array()
        scale = survey.mm_per_px / 1000.0                     # metres per pixel
        corners = poses[:, :2] / scale - [(w - 1) / 2, (h - 1) / 2]
        corners = np.round(corners - corners.min(axis=0)).astype(int)
        height, width = corners[:, 1].max() + h, corners[:, 0].max() + w
        total = np.zeros((height, width), np.float32)
        count = np.zeros((height, width), np.float32)
        for (x0, y0), frame in zip(corners, survey.frames):
            total[y0:y0 + h, x0:x0 + w] += to_gray(frame.image)
            count[y0:y0 + h, x0:x0 + w] += 1
        mosaic = total / np.maximum(count, 1)
        placements = np.column_stack([corners[:, 0] + (w - 1) / 2, corners[:, 1] + (h - 1) / 2,
                                      np.zeros(len(corners))])
        return GroundMap(features=mosaic, gray=mosaic.clip(0, 255).astype(np.uint8),
                         placements=placements, frame_poses=poses, frame_size=(h, w),
                         mm_per_px=survey.mm_per_px, method=self.name, config=self.config_dict())

    def locate(self, gmap, image, *, near=None, radius_px=None, candidates=1) -> Estimate:
        self.check_map(gmap)
        query = to_gray(image)
        th, tw = query.shape
        if th > gmap.features.shape[0] or tw > gmap.features.shape[1] or query.std() == 0:
            return Estimate.not_located()
        scores = np.nan_to_num(cv2.matchTemplate(gmap.features, query, cv2.TM_CCOEFF_NORMED), nan=-1.0)
        row, col = np.unravel_index(int(np.argmax(scores)), scores.shape)
        best = float(scores[row, col])
        # Confidence: how far the best peak stands above the best one elsewhere.
        others = scores.copy()
        others[max(0, row - th // 2):row + th // 2 + 1, max(0, col - tw // 2):col + tw // 2 + 1] = -1
        second = float(others.max())
        confidence = float(np.clip((best - second) / max(best, 1e-6), 0, 1))
        return Estimate(col + (tw - 1) / 2, row + (th - 1) / 2, 0.0, best, confidence,
                        best >= self.config.min_score).answer_as_candidates(candidates)
