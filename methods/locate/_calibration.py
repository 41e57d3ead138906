"""Decision thresholds set from null distributions, at a chosen false-positive rate.

A score means little on its own: a Schwartz score of 0.4 may be a sure match
on one floor and chance on another. As ASHLAR does for tile registration,
groundmap measures what the score looks like when the answer is known to be
wrong (a *null* sample) and puts the threshold where only a chosen fraction
of those wrong answers would pass:

- pair registration: pairs of survey frames known NOT to overlap (far apart
  in the plan), registered at a real neighbour's nominal offset; a pair
  passes at a false-match rate of e.g. 1 %;
- localization: a query's best match *away from its true place*. Crops of
  survey frames are located with every placement overlapping their true
  place in the map ignored; the best score that remains is what a wrong
  location scores on this floor, with this method. On a floor whose texture
  repeats (laminate prints) that includes the repeated copies, which is
  exactly what an off-map query on such a floor matches. The crops must
  come from camera frames, not from the map's gray mosaic: blended mosaic
  pixels are smoother than a camera picture and scored lower everywhere
  (on the laminate floor the mosaic null's 99th percentile was 0.992
  against 0.996 for frame crops and 0.998 for real off-map queries). It
  costs no extra recording and no map rebuild, and never uses the bench's
  off-map test set. (Mirrored crops, never a rigid motion of the floor, are
  cheaper but only model unique texture: on the laminate floor a threshold
  from them let 41–54 % of off-map queries through.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...errors import UserError

#: Top null scores :func:`tail_threshold` fits by default.
TAIL = 10


def min_null_samples(rate: float, *, tail: bool = False) -> int:
    """Fewest null samples that can show a false-positive rate of ``rate``: ⌈1 / rate⌉, and more
    than :data:`TAIL` when :func:`tail_threshold` is fitted too (``tail``)."""
    return max(int(math.ceil(1.0 / rate - 1e-9)), TAIL + 1 if tail else 0)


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


def tail_threshold(null_scores, rate: float, *, tail: int = TAIL, confidence: float = 0.9) -> float:
    """A threshold whose false-positive rate stays below ``rate`` with ``confidence``, from the null's tail.

    The plain order statistic keeps the rate only on average over
    calibrations: the maximum of 100 null scores is exceeded by more than
    3 % of fresh false answers in one calibration of 20. Here the ``tail``
    highest null scores, as ``z = −log(1 − score)`` (scores up to 1), are
    taken as exponential excesses over the next one (the peaks-over-threshold
    model); the excess scale is raised to its one-sided ``confidence`` bound
    (chi-square) and the tail extrapolated to ``rate``.

    Parameters
    ----------
    null_scores : array_like
        Null scores (at most 1; non-finite ignored).
    rate : float
        Accepted false-positive rate, below ``tail / len(null_scores)``.
    tail : int
        Number of top scores fitted.
    confidence : float
        Confidence of the excess-scale bound, in (0, 1).

    Returns
    -------
    float
    """
    from scipy.stats import chi2

    scores = np.sort(np.asarray(null_scores, float).ravel())
    scores = scores[np.isfinite(scores)]
    if len(scores) <= tail or not 0.0 < rate < tail / len(scores) or not 0.0 < confidence < 1.0:
        raise UserError(f"tail_threshold: need more than tail={tail} scores ({len(scores)} given), "
                        f"0 < rate={rate} < tail/n and confidence={confidence} in (0, 1)")
    z = -np.log1p(-np.clip(scores, None, 1.0 - 1e-12))
    base, top = z[-tail - 1], z[-tail:]
    scale = 2.0 * tail * float((top - base).mean()) / float(chi2.ppf(1.0 - confidence, 2 * tail))
    return float(-np.expm1(-(base + scale * math.log(tail / (len(scores) * rate)))))


def calibrate(null_scores, rate: float, *, min_samples: int | None = None,
              tail_confidence: float | None = None) -> Calibration:
    """:func:`threshold_at_rate` with a summary of the null distribution.

    Parameters
    ----------
    null_scores, rate, min_samples
        See :func:`threshold_at_rate`.
    tail_confidence : float, optional
        Also require :func:`tail_threshold` at this confidence (the higher
        of the two is used), so that one calibration, not only the average
        one, keeps the rate.

    Returns
    -------
    Calibration
    """
    threshold = threshold_at_rate(null_scores, rate, min_samples=min_samples)
    scores = np.asarray(null_scores, float).ravel()
    scores = scores[np.isfinite(scores)]
    if tail_confidence is not None:
        threshold = max(threshold, tail_threshold(scores, rate, confidence=tail_confidence))
    return Calibration(threshold, float(rate), int(len(scores)), float(np.median(scores)),
                       float(scores.max()))


def frame_crops(frames, placements: np.ndarray, crop_shape: tuple[int, int], count: int, *,
                seed: int = 0) -> list[tuple[np.ndarray, tuple[float, float]]]:
    """Random crops of survey frames, with the map position of each crop's centre.

    Every frame is used once before any is used twice, so crops as large as
    the frames (whose position is fixed) are distinct samples.

    Parameters
    ----------
    frames : sequence of ndarray
        Gray survey frames (all one size).
    placements : ndarray, shape (len(frames), 3)
        Each frame's placement ``(x_px, y_px, yaw)`` in the map; frames with
        a NaN placement are skipped.
    crop_shape : (int, int)
        ``(height, width)`` of the crops (the queries to imitate).
    count : int
        Number of crops.
    seed : int
        Seed of the frames and positions drawn.

    Returns
    -------
    list of (ndarray, (float, float))
        Each crop (float32) and the map position of its centre.

    Raises
    ------
    UserError
        No placed frame, crops larger than the frames, or whole-frame crops
        asked of fewer frames than ``count`` (they would repeat).
    """
    usable = [k for k in range(len(frames)) if not np.isnan(placements[k, 0])]
    h, w = int(crop_shape[0]), int(crop_shape[1])
    if not usable:
        raise UserError("no placed survey frame to cut off-map null queries from")
    fh, fw = frames[usable[0]].shape[:2]
    if h > fh or w > fw:
        raise UserError(f"crops of {h}×{w} px do not fit in the survey frames ({fh}×{fw} px); "
                        "null queries of that size cannot be cut from them")
    if (h, w) == (fh, fw) and count > len(usable):
        raise UserError(f"{count} whole-frame null queries asked of only {len(usable)} placed survey frames: "
                        "keep more frames (a smaller null_frame_step) or ask fewer (null_queries)")
    rng = np.random.default_rng(seed)
    order = np.concatenate([rng.permutation(usable) for _ in range(-(-int(count) // len(usable)))])
    out = []
    for k in order[:int(count)]:
        y0, x0 = int(rng.integers(fh - h + 1)), int(rng.integers(fw - w + 1))
        du, dv = x0 + (w - 1) / 2.0 - (fw - 1) / 2.0, y0 + (h - 1) / 2.0 - (fh - 1) / 2.0
        x, y, yaw = placements[k]
        centre = (float(x + np.cos(yaw) * du - np.sin(yaw) * dv), float(y + np.sin(yaw) * du + np.cos(yaw) * dv))
        out.append((np.asarray(frames[k][y0:y0 + h, x0:x0 + w], np.float32), centre))
    return out


def null_crop_scores(score_elsewhere: Callable[[np.ndarray, tuple[float, float]], float], frames,
                     placements: np.ndarray, crop_shape: tuple[int, int], count: int, *, seed: int = 0,
                     part: slice = slice(None)) -> list[float]:
    """Scores of survey crops at their best false place: the null sample of a located threshold.

    Parameters
    ----------
    score_elsewhere : callable
        ``score_elsewhere(gray_crop, (x_px, y_px)) -> float``: the method's
        final score for the crop at its best place among those that do not
        overlap its true centre ``(x_px, y_px)`` (0 when it finds nothing),
        computed exactly as ``locate`` computes its score.
    frames, placements
        Gray survey frames and their placements in the map (see :func:`frame_crops`).
    crop_shape : (int, int)
        The queries' ``(height, width)``: the threshold depends on it.
    count : int
        Number of null crops (see :func:`min_null_samples`).
    seed : int
        Seed of the crops.
    part : slice
        Which of the ``count`` crops to score (the same crops in every
        process, so that parts scored apart add up to the whole sample).

    Returns
    -------
    list of float
    """
    crops = frame_crops(frames, placements, crop_shape, count, seed=seed)[part]
    return [float(score_elsewhere(crop, centre)) for crop, centre in crops]
