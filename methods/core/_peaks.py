"""Peaks of a score surface: the best placement, sub-pixel, and the next distinct one.

A template's answer is the highest score of its surface (:func:`find_peak`);
``second``, the highest local maximum outside an exclusion radius, says how
much it stands out. :func:`distinct_peaks` gives the best few, as the
coarse-to-fine searches hand on candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...errors import UserError
from ._features import as_feature


@dataclass(frozen=True)
class Peak:
    """The best placement of a template in a score surface.

    Attributes
    ----------
    x, y : float
        Sub-pixel top-left placement (x = column, y = row).
    score : float
        Score at the integer maximum; 0 when nothing matched.
    second : float
        Score of the next distinct peak (highest local maximum farther than
        the exclusion radius); 0 if there is none.
    ix, iy : int
        Integer placement of the maximum.
    """

    x: float
    y: float
    score: float
    second: float
    ix: int
    iy: int

    @classmethod
    def none(cls) -> "Peak":
        """The answer when nothing matched (score 0)."""
        return cls(0.0, 0.0, 0.0, 0.0, 0, 0)

    def shifted(self, dx: int, dy: int) -> "Peak":
        """The same peak with its placement offset by whole pixels."""
        return Peak(self.x + dx, self.y + dy, self.score, self.second, self.ix + dx, self.iy + dy)


def _parabola(lo: float, mid: float, hi: float) -> float:
    """Vertex offset of the parabola through three samples, clamped to ±0.5 (0 if not a maximum)."""
    curvature = lo - 2.0 * mid + hi
    if curvature >= 0.0:
        return 0.0
    return min(0.5, max(-0.5, 0.5 * (lo - hi) / curvature))   # scalars: no numpy call


def subpixel_peak(scores: np.ndarray, iy: int, ix: int) -> tuple[float, float]:
    """Separable parabola fit on the 3×3 neighbourhood; no offset along an axis at the border."""
    mid = float(scores[iy, ix])
    dy = _parabola(float(scores[iy - 1, ix]), mid, float(scores[iy + 1, ix])) \
        if 0 < iy < scores.shape[0] - 1 else 0.0
    dx = _parabola(float(scores[iy, ix - 1]), mid, float(scores[iy, ix + 1])) \
        if 0 < ix < scores.shape[1] - 1 else 0.0
    return ix + dx, iy + dy


def local_maxima(scores: np.ndarray) -> np.ndarray:
    """Boolean mask of pixels not smaller than any of their 8 neighbours."""
    return scores >= cv2.dilate(scores, np.ones((3, 3), np.uint8))


def _second(scores: np.ndarray, iy: int, ix: int, exclusion_px: float) -> float:
    """Highest local maximum farther than ``exclusion_px`` (Chebyshev) from (iy, ix)."""
    r = int(np.ceil(exclusion_px))
    peaks = np.where(local_maxima(scores), scores, 0.0)
    peaks[max(iy - r, 0):iy + r + 1, max(ix - r, 0):ix + r + 1] = 0.0
    return float(peaks.max())


def peak_in(scores: np.ndarray, region=None, *, exclusion_px: float = 8.0) -> Peak:
    """:func:`find_peak` restricted to ``region = (y0, y1, x0, x1)`` (half-open) of ``scores``.

    The rows and columns around the region still serve the sub-pixel fit, so
    a caller can compute one pixel of margin and keep the fit exact.
    """
    y0, y1, x0, x1 = region if region is not None else (0, scores.shape[0], 0, scores.shape[1])
    inner = scores[y0:y1, x0:x1]
    if inner.size == 0:
        return Peak.none()
    iy, ix = np.unravel_index(int(np.argmax(inner)), inner.shape)
    best = float(inner[iy, ix])
    if not best > 0.0:
        return Peak.none()
    x, y = subpixel_peak(scores, y0 + iy, x0 + ix)
    second = _second(inner, iy, ix, exclusion_px)
    return Peak(float(x - x0), float(y - y0), best, second, int(ix), int(iy))


def find_peak(scores, *, exclusion_px: float | None = None) -> Peak:
    """Best placement in a score surface, sub-pixel, and the next distinct peak.

    Parameters
    ----------
    scores : (M, N) ndarray
        Score per top-left placement, e.g. from :func:`schwartz_scores`.
    exclusion_px : float, optional
        Radius (Chebyshev, px) around the best peak inside which no second
        peak is looked for; default 8 px. Pass a fraction of the template
        size when peaks are broad.

    Returns
    -------
    Peak
        ``Peak.none()`` (score 0) when the surface is empty or has no positive value.
    """
    exclusion_px = 8.0 if exclusion_px is None else float(exclusion_px)
    if not (np.isfinite(exclusion_px) and exclusion_px >= 0):
        raise UserError(f"find_peak: exclusion_px={exclusion_px}; need a finite radius ≥ 0 px")
    if not isinstance(scores, np.ndarray) or scores.ndim != 2:
        raise UserError("find_peak: scores must be a 2-D ndarray (e.g. from schwartz_scores)")
    if scores.size == 0:
        return Peak.none()
    surface = as_feature(scores, name="scores", allow_complex=False)
    return peak_in(surface, exclusion_px=exclusion_px)



def distinct_peaks(scores: np.ndarray, count: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` highest local maxima, pairwise farther than ``radius`` (Chebyshev), best first.

    Returns their integer ``(row, column)`` placements (K, 2) and scores (K,).
    """
    mask = local_maxima(scores) & (scores > 0)
    flat = np.flatnonzero(mask)
    values = scores.ravel()[flat]
    if flat.size > 32 * count:  # only the top few need sorting
        keep = np.argpartition(values, flat.size - 32 * count)[-32 * count:]
        flat, values = flat[keep], values[keep]
    order = np.argsort(values, kind="stable")[::-1]
    ys, xs = np.divmod(flat[order], scores.shape[1])
    values = values[order]
    alive = np.ones(len(order), bool)
    chosen: list[int] = []
    while len(chosen) < count and alive.any():
        first = int(np.argmax(alive))
        chosen.append(first)
        alive &= np.maximum(np.abs(ys - ys[first]), np.abs(xs - xs[first])) > radius
    return np.column_stack([ys[chosen], xs[chosen]]).astype(np.intp), values[chosen].astype(np.float64)


def distinct_rivals(surface: np.ndarray, best: tuple[int, int], template_shape: tuple[int, int],
                    count: int, *, places: bool = False):
    """Scores of the ``count`` best local maxima of ``surface`` that share no floor with ``best``.

    A rival's window must not overlap the window at ``best`` (else it is the
    same match seen a little off), and rivals lie at least half a window
    apart from each other (else two of them are one peak's shoulders).

    Parameters
    ----------
    surface : ndarray, (rows, cols)
        Scores of the placements of one search, at any level.
    best : (int, int)
        ``(row, col)`` of the best placement in ``surface``.
    template_shape : (int, int)
        The template's size at that level.
    count : int
        Most rivals returned.
    places : bool
        Also return their ``(row, col)`` placements in ``surface``.

    Returns
    -------
    ndarray of float64
        Best first; fewer than ``count`` when the surface has no room for them
        (with ``places``: and a (K, 2) integer array of their placements).
    """
    h, w = (max(int(v), 1) for v in template_shape)
    ys, xs = np.nonzero(local_maxima(surface) & (surface > 0))
    values = surface[ys, xs].astype(np.float64)
    apart = (np.abs(ys - best[0]) >= h) | (np.abs(xs - best[1]) >= w)
    order = np.argsort(-values[apart], kind="stable")[:64 * count]
    ys, xs, values = ys[apart][order], xs[apart][order], values[apart][order]
    alive = np.ones(len(values), bool)
    chosen: list[int] = []
    while len(chosen) < count and alive.any():
        first = int(np.argmax(alive))
        chosen.append(first)
        alive &= (np.abs(ys - ys[first]) >= max(h // 2, 1)) | (np.abs(xs - xs[first]) >= max(w // 2, 1))
    if places:
        return values[chosen], np.column_stack([ys[chosen], xs[chosen]]).astype(np.intp).reshape(-1, 2)
    return values[chosen]


def candidate_places(scores: np.ndarray, count: int, radius: int) -> list[tuple[float, float]]:
    """Sub-pixel ``(y, x)`` of the ``count`` highest local maxima, pairwise farther than ``radius``."""
    places, _ = distinct_peaks(scores, count, radius)
    return [subpixel_peak(scores, iy, ix)[::-1] for iy, ix in places]
