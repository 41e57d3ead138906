"""Keypoint votes for a query's centre: each match of a query keypoint to a map keypoint, turned by the
difference of their angles, says where the query's centre lies; the densest vote peaks are the places
a keypoint method (ORB), the place index and the any-heading stage look at."""

from __future__ import annotations

import numpy as np


def vote_centres(query_xy, query_angle, map_xy, map_angle, query_shape) -> np.ndarray:
    """Map position of the query centre that each keypoint match implies, ``(N, 2)``.

    A match ties a query keypoint to a map keypoint; the difference of their
    ORB angles (degrees, from +x towards +y) is the query's rotation, and the
    query centre lies at the keypoint's offset from it turned by that rotation.

    Parameters
    ----------
    query_xy, map_xy : (N, 2) ndarray
        Matched keypoint positions (px) in the query and in the map.
    query_angle, map_angle : (N,) ndarray
        Their ORB angles, degrees.
    query_shape : (int, int)
        ``(h, w)`` of the query.
    """
    h, w = query_shape
    theta = np.deg2rad(np.asarray(map_angle, np.float64) - np.asarray(query_angle, np.float64))
    cos, sin = np.cos(theta), np.sin(theta)
    arm = np.array([(w - 1) / 2.0, (h - 1) / 2.0]) - np.asarray(query_xy, np.float64)
    map_xy = np.asarray(map_xy, np.float64)
    return np.column_stack([map_xy[:, 0] + cos * arm[:, 0] - sin * arm[:, 1],
                            map_xy[:, 1] + sin * arm[:, 0] + cos * arm[:, 1]])


def vote_peaks(centres: np.ndarray, bin_px: float, *, peaks: int, min_votes: int) -> list[tuple[float, float, float]]:
    """The densest places among vote ``centres``: windows ``(x, y, radius)``, most votes first.

    Votes fall into square bins of ``bin_px``; a peak is the 2×2 block of
    bins with the most votes (so a cluster split by a bin edge still counts
    whole), its window centred on the mean of those votes with radius
    ``bin_px``. Blocks overlapping a chosen one are not chosen again; blocks
    with fewer than ``min_votes`` votes are not peaks.
    """
    centres = np.asarray(centres, np.float64).reshape(-1, 2)
    # Bins start one bin before 0 (a centre may lie just off the map); votes further off are dropped.
    bins = np.floor(centres / bin_px).astype(np.int64) + 1
    keep = (bins >= 0).all(axis=1)
    centres, bins = centres[keep], bins[keep]
    if len(centres) < min_votes:
        return []
    cols, rows = int(bins[:, 0].max()) + 2, int(bins[:, 1].max()) + 2
    votes = np.bincount(bins[:, 1] * cols + bins[:, 0], minlength=rows * cols).reshape(rows, cols)
    blocks = votes[:-1, :-1] + votes[1:, :-1] + votes[:-1, 1:] + votes[1:, 1:]
    windows = []
    for _ in range(peaks):
        iy, ix = np.unravel_index(int(np.argmax(blocks)), blocks.shape)
        if blocks[iy, ix] < min_votes:
            break
        inside = ((bins[:, 0] - ix) // 2 == 0) & ((bins[:, 1] - iy) // 2 == 0)
        x, y = centres[inside].mean(axis=0)
        windows.append((float(x), float(y), float(bin_px)))
        blocks[max(iy - 1, 0):iy + 2, max(ix - 1, 0):ix + 2] = 0
    return windows
