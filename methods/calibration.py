"""Decision thresholds set from null distributions, at a chosen false-positive rate.

A score means little on its own: a Schwartz score of 0.4 may be a sure match
on one floor and chance on another. As ASHLAR does for tile registration,
groundmap measures what the score looks like when the answer is known to be
wrong (a *null* sample) and puts the threshold where only a chosen fraction
of those wrong answers would pass:

- pair registration: pairs of survey frames known NOT to overlap (far apart
  in the plan), registered at a real neighbour's nominal offset; a pair
  passes at a false-match rate of e.g. 1 %;
- localization: queries known NOT to be in the map. :func:`mirrored_crops`
  cuts them from the survey itself, mirrored: the same floor, camera and
  light, so the same score statistics, but a mirror image is never a rigid
  motion of the floor, so no place in the map truly matches it. (A half
  turn would be, for a rotation-robust search, which is why both mirrors
  are used but never together.) This costs no extra recording and no map
  rebuild, and it is never the bench's off-map test set. A map file keeps
  no survey frames, so :func:`calibrate_located` cuts them from the map's
  own gray mosaic, under the frames' placements (:func:`frame_windows`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from datasets.errors import UserError


def min_null_samples(rate: float) -> int:
    """Fewest null samples that can show a false-positive rate of ``rate``: ⌈1 / rate⌉."""
    return int(math.ceil(1.0 / rate - 1e-9))


def threshold_at_rate(null_scores, rate: float, *, min_samples: int | None = None) -> float:
    """The score that a wrong answer exceeds with probability at most ``rate``.

    Parameters
    ----------
    null_scores : array_like of float
        Scores of answers known to be wrong; non-finite values are dropped.
    rate : float
        Accepted false-positive rate in (0, 1), e.g. 0.01.
    min_samples : int, optional
        Fewest finite samples accepted; default :func:`min_null_samples`
        (100 at 1 %), below which the rate cannot be told from zero.

    Returns
    -------
    float
        The ``(k+1)``-th highest null sample with ``k = ⌊rate·(n+1)⌋ − 1``:
        a score must be strictly greater to pass. A fresh null sample then
        exceeds it with probability ``(k+1)/(n+1) ≤ rate`` (order statistics
        of a continuous distribution), so the promised rate holds on new
        data and not only on the samples.

    Raises
    ------
    UserError
        Rate outside (0, 1) or too few null samples.
    """
    if not (0.0 < rate < 1.0):
        raise UserError(f"false-positive rate {rate}: need a fraction in (0, 1), e.g. 0.01")
    scores = np.asarray(null_scores, float).ravel()
    scores = np.sort(scores[np.isfinite(scores)])
    needed = min_null_samples(rate) if min_samples is None else int(min_samples)
    if len(scores) < max(needed, 1):
        raise UserError(f"only {len(scores)} null samples for a false-positive rate of {rate:g}; "
                        f"need at least {needed}: raise the rate or give more null samples")
    allowed_above = max(int(math.floor(rate * (len(scores) + 1) + 1e-9)) - 1, 0)
    return float(scores[len(scores) - 1 - allowed_above])


def exceedance_rate(scores, threshold: float) -> float:
    """Fraction of finite ``scores`` strictly above ``threshold`` (the rate a threshold lets through)."""
    values = np.asarray(scores, float).ravel()
    values = values[np.isfinite(values)]
    return float((values > threshold).mean()) if len(values) else 0.0


@dataclass(frozen=True)
class Calibration:
    """A threshold and the null distribution it came from.

    Attributes
    ----------
    threshold : float
        Scores strictly above it pass.
    rate : float
        The false-positive rate it was set for.
    samples : int
        Number of null samples.
    null_median, null_max : float
        Where the null distribution lies, for reports.
    """

    threshold: float
    rate: float
    samples: int
    null_median: float
    null_max: float

    def passes(self, score: float) -> bool:
        """Does ``score`` pass the threshold?"""
        return bool(score > self.threshold)

    def to_dict(self) -> dict:
        """JSON-serialisable form for map metadata and reports."""
        return {"threshold": self.threshold, "rate": self.rate, "samples": self.samples,
                "null_median": self.null_median, "null_max": self.null_max}

    @classmethod
    def from_dict(cls, data: dict) -> "Calibration":
        return cls(float(data["threshold"]), float(data["rate"]), int(data["samples"]),
                   float(data["null_median"]), float(data["null_max"]))


def calibrate(null_scores, rate: float, *, min_samples: int | None = None) -> Calibration:
    """:func:`threshold_at_rate` with a summary of the null distribution.

    Parameters
    ----------
    null_scores, rate, min_samples
        See :func:`threshold_at_rate`.

    Returns
    -------
    Calibration
    """
    threshold = threshold_at_rate(null_scores, rate, min_samples=min_samples)
    scores = np.asarray(null_scores, float).ravel()
    scores = scores[np.isfinite(scores)]
    return Calibration(threshold, float(rate), int(len(scores)), float(np.median(scores)),
                       float(scores.max()))


def mirrored_crops(images, crop_shape: tuple[int, int], count: int, *, seed: int = 0) -> list[np.ndarray]:
    """Off-map queries cut from survey pictures: random crops, each mirrored left–right or up–down.

    Parameters
    ----------
    images : sequence of ndarray
        Survey pictures (gray or BGR), each at least ``crop_shape``.
    crop_shape : (int, int)
        ``(height, width)`` of the queries to imitate.
    count : int
        Number of crops.
    seed : int
        Seed of the random frames, positions and mirror axes.

    Returns
    -------
    list of ndarray
        ``count`` contiguous crops of the images' dtype; even-numbered ones
        mirrored left–right, odd-numbered ones up–down.
    """
    h, w = (int(v) for v in crop_shape)
    usable = [im for im in images if im.shape[0] >= h and im.shape[1] >= w]
    if not usable:
        raise UserError(f"no survey picture is at least {h}×{w} px; off-map queries of that size "
                        "cannot be cut from it")
    rng = np.random.default_rng(seed)
    out = []
    for k in range(int(count)):
        image = usable[int(rng.integers(len(usable)))]
        y0 = int(rng.integers(image.shape[0] - h + 1))
        x0 = int(rng.integers(image.shape[1] - w + 1))
        crop = image[y0:y0 + h, x0:x0 + w]
        out.append(np.ascontiguousarray(crop[:, ::-1] if k % 2 == 0 else crop[::-1, :]))
    return out


def frame_windows(gray_map: np.ndarray, placements: np.ndarray, frame_size: tuple[int, int]) -> list[np.ndarray]:
    """The map's gray under each placed survey frame (the axis-aligned box around its centre, inside the map)."""
    h, w = frame_size
    out = []
    for x, y in placements[~np.isnan(placements[:, 0]), :2]:
        x0, y0 = int(round(x - (w - 1) / 2.0)), int(round(y - (h - 1) / 2.0))
        x0, y0 = min(max(x0, 0), gray_map.shape[1] - w), min(max(y0, 0), gray_map.shape[0] - h)
        if x0 >= 0 and y0 >= 0:
            out.append(gray_map[y0:y0 + h, x0:x0 + w])
    return out


def calibrate_located(score_of: Callable[[np.ndarray], float], gray_map: np.ndarray, placements: np.ndarray,
                      frame_size: tuple[int, int], crop_shape: tuple[int, int], *, rate: float = 0.01,
                      count: int | None = None, seed: int = 0) -> Calibration:
    """The score a query must beat to be called located, from off-map queries of its size.

    Parameters
    ----------
    score_of : callable
        ``score_of(gray_query) -> float``: the method's final score for a
        query (0 when it finds nothing), exactly as ``locate`` computes it.
    gray_map : ndarray
        The map's gray mosaic.
    placements : ndarray, shape (N, 3)
        The survey frames' placements in the map.
    frame_size : (int, int)
        The survey frames' ``(height, width)``.
    crop_shape : (int, int)
        The queries' ``(height, width)``.
    rate : float
        Accepted false-location rate.
    count : int, optional
        Number of off-map queries; default :func:`min_null_samples` of ``rate``.
    seed : int
        Seed of the crops.

    Returns
    -------
    Calibration
    """
    count = min_null_samples(rate) if count is None else int(count)
    crops = mirrored_crops(frame_windows(gray_map, placements, frame_size), crop_shape, count, seed=seed)
    return calibrate([float(score_of(np.asarray(c, np.float32))) for c in crops], rate)
