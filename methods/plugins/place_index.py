"""Where on a large map might a query lie? ORB keypoints of the gray mosaic vote (a place index).

A whole-map Schwartz search costs FFTs of the whole (reduced) map, so its
time grows with the floor (issue 19: 7 ms at 6 m², 50 ms at 100 m²). On a
tiled map the global search is split in two: this index proposes a few
places, and the exact Schwartz search runs in a window around each (reading
only the tiles there); the best score wins. The index is the ORB method's
first stage (:mod:`methods.plugins.orb`: keypoints of the gray mosaic in a
FLANN LSH table per pyramid level, Lowe's ratio test, a Hough vote of every
match for the query's centre), so its cost is that of the query's keypoints
and of LSH lookups, whose buckets fill only slowly as the map grows (16-bit
keys: 65 536 buckets per table and level). When the vote misses the true
place (a small crop has few keypoints), the windows hold no true match and
the answer is a wrong place or none: docs/performance.md gives the shares.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .orb import MIN_VOTE_BIN_PX, Keypoints, OrbConfig, OrbIndex, vote_centres, vote_peaks

#: The index's options: the ORB method's, with two votes enough for a peak (a window costs one
#: windowed search; a third vote is often missing on a small crop).
INDEX_CONFIG = OrbConfig(min_votes=2)

#: Keypoint arrays a map keeps for the index (``GroundMap.extras``).
EXTRAS = ("place_xy", "place_angle", "place_octave", "place_descriptors")

#: Side (px) of the blocks the map's keypoints are detected in (bounded memory), and their overlap:
#: a keypoint is kept by the block whose core holds it, with its whole patch at every pyramid level.
DETECT_BLOCK_PX = 2048
DETECT_OVERLAP_PX = 128


def _detector(config: OrbConfig, keypoints: int) -> cv2.ORB:
    return cv2.ORB_create(nfeatures=keypoints, scaleFactor=config.scale_factor, nlevels=config.levels,
                          edgeThreshold=config.patch_size, patchSize=config.patch_size,
                          fastThreshold=config.fast_threshold)


def detect(image: np.ndarray, config: OrbConfig, keypoints: int) -> Keypoints:
    """ORB keypoints of a uint8 image, its border reflected first so that keypoints near it count."""
    pad = config.patch_size
    padded = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_REFLECT)
    found, descriptors = _detector(config, keypoints).detectAndCompute(padded, None)
    if descriptors is None or not found:
        found, descriptors = (), np.zeros((0, 32), np.uint8)
    return Keypoints(xy=np.array([k.pt for k in found], np.float32).reshape(-1, 2) - pad,
                     angle=np.array([k.angle for k in found], np.float32),
                     octave=np.array([k.octave for k in found], np.int16), descriptors=descriptors)


def map_keypoints(gray, config: OrbConfig = INDEX_CONFIG) -> dict[str, np.ndarray]:
    """The index's keypoints of a gray mosaic (ndarray or tiled), detected block by block: ``EXTRAS``."""
    rows, cols = gray.shape
    parts = []
    for y in range(0, rows, DETECT_BLOCK_PX):
        for x in range(0, cols, DETECT_BLOCK_PX):
            y0, x0 = max(y - DETECT_OVERLAP_PX, 0), max(x - DETECT_OVERLAP_PX, 0)
            block = np.ascontiguousarray(gray[y0:y + DETECT_BLOCK_PX + DETECT_OVERLAP_PX,
                                              x0:x + DETECT_BLOCK_PX + DETECT_OVERLAP_PX])
            if not block.any():
                continue
            kp = detect(block, config, config.map_keypoints)
            xy = kp.xy + (x0, y0)
            core = ((xy[:, 0] >= x) & (xy[:, 0] < x + DETECT_BLOCK_PX)
                    & (xy[:, 1] >= y) & (xy[:, 1] < y + DETECT_BLOCK_PX))
            parts.append((xy[core], kp.angle[core], kp.octave[core], kp.descriptors[core]))
    if not parts:
        return {"place_xy": np.zeros((0, 2), np.float32), "place_angle": np.zeros(0, np.float32),
                "place_octave": np.zeros(0, np.int16), "place_descriptors": np.zeros((0, 32), np.uint8)}
    return {name: np.concatenate([p[k] for p in parts]) for k, name in enumerate(EXTRAS)}


class PlaceIndex:
    """Vote for the places a query may lie at, over a map's keypoints.

    Parameters
    ----------
    extras : dict
        The map's ``EXTRAS`` arrays (:func:`map_keypoints`).
    config : OrbConfig
        Detection, ratio test, LSH and vote options (the ORB method's).
    """

    def __init__(self, extras: dict, config: OrbConfig = INDEX_CONFIG):
        self.config = config
        keypoints = Keypoints(*(np.asarray(extras[name]) for name in EXTRAS))
        self.index = OrbIndex(keypoints, tables=config.lsh_tables, key_bits=config.lsh_key_bits, seed=config.seed)

    def windows(self, gray: np.ndarray, *, peaks: int | None = None) -> list[tuple[float, float, float, float]]:
        """Inclusive windows ``(x0, y0, x1, y1)`` of top-left placements of the query ``gray``, best vote first.

        Each is centred on a vote peak, its half-width the vote bin (the
        error of a vote: ORB's angle error times the query's half diagonal).
        Empty when the query has too few matches to vote.
        """
        c = self.config
        image = np.clip(np.rint(gray), 0, 255).astype(np.uint8)
        query = detect(image, c, c.query_keypoints)
        if len(query) < c.min_votes:
            return []
        q, m = self.index.nearest(query, c.ratio)
        if len(q) < c.min_votes:
            return []
        kp = self.index.keypoints
        h, w = image.shape
        centres = vote_centres(query.xy[q], query.angle[q], kp.xy[m], kp.angle[m], (h, w))
        bin_px = max(MIN_VOTE_BIN_PX, math.hypot(h, w) / 2.0 * math.sin(math.radians(c.angle_error_deg)))
        found = vote_peaks(centres, bin_px, peaks=peaks or c.vote_peaks, min_votes=c.min_votes)
        return [(x - (w - 1) / 2.0 - r, y - (h - 1) / 2.0 - r, x - (w - 1) / 2.0 + r, y - (h - 1) / 2.0 + r)
                for x, y, r in found]
