"""What a search offers the located rule: the best, its rivals and a null surface on one level.

:func:`surface_evidence` reads it from the surface a search ranked its places
on (:class:`methods.core._levels.Query` keeps it) and scores the same
placements once more with the query's features turned by 180°: the null
surface of :mod:`methods.locate._rules`. On a coarse level that costs one
FFT of the map reduced ``levels`` times; in a window, one block.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._levels import Level, Query
from ._peaks import Peak, distinct_peaks, distinct_rivals
from ._window import window_edge

#: Rivals of the best handed to the rule (the copies an ``ambiguous`` answer can list come from them).
RIVALS = 16
#: Null peaks are local maxima this far apart (px at full resolution; at least 2 of the level's
#: pixels): about the features' correlation length, so that they are nearly independent.
NULL_SPACING_PX = 8
#: Null peaks taken from the surface (the rule uses the upper tail of them).
NULL_COUNT = 64
#: Null peaks read again at full resolution (:func:`surface_evidence`): more than the rule's upper
#: tail (its ``TRIM + NULL_PEAKS``), for the order the finer reading changes.
NULL_REFINED = 24
#: A window's null covers at least this many placements a side (a window of radius 64 px).
NULL_MIN_SIDE = 129


@dataclass(frozen=True)
class Evidence:
    """What one search offers the located rule.

    Attributes
    ----------
    best : float
        Score of the best place on the ranking surface.
    place : (float, float)
        Map-pixel centre of the best place (the search's answer).
    rivals : ndarray
        Scores of the best distinct rivals on the same surface, best first.
    rival_places : ndarray
        Their map-pixel centres, (K, 2) as (x, y).
    null : ndarray
        Peak scores of the null surface (the query turned by 180°), best first.
    at_edge : bool
        The best lies on an edge of the search window that the map's border does not set.
    null_share : float
        Placements of the query's surface over those of the null's (below 1
        when a small window's null was widened, :func:`null_surface`).
    """

    best: float
    place: tuple[float, float]
    rivals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rival_places: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    null: np.ndarray = field(default_factory=lambda: np.zeros(0))
    at_edge: bool = False
    null_share: float = 1.0


@dataclass(frozen=True)
class InlierEvidence:
    """What a keypoint fit offers the located rule (:class:`methods.locate._rules.InlierRule`).

    Attributes
    ----------
    inliers : int
        RANSAC inliers of the fitted similarity.
    scale : float
        Its scale (1 at the map's).
    inside : bool
        Whether the fitted place lies inside the search window.
    """

    inliers: int
    scale: float
    inside: bool


def null_view(template: np.ndarray) -> np.ndarray:
    """The template turned by 180°: a rigid motion, so the same texture statistics, anisotropy and
    feature values (orientation features: an orientation turned by 180° is the same orientation), at a
    heading the floor does not show at the query's place."""
    return np.ascontiguousarray(template[::-1, ::-1])


def null_peaks(surface: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """The best local maxima of a null surface, :data:`NULL_SPACING_PX` apart, best first: their
    placements in ``surface`` (K, 2) and scores."""
    radius = max(2, -(-NULL_SPACING_PX // factor))
    return distinct_peaks(surface, NULL_COUNT, radius)


def full_scores(full: Level, query: Query, places: np.ndarray, factor: int, rows, cols):
    """The best full-resolution score within one coarse pixel of each coarse placement (rows, columns
    of a level ``factor`` times coarser), inside the searched ``rows × cols``: a peak read at the
    resolution the best's score is read at (a coarse surface blurs a true match's peak down to
    the chance peaks' level, more on a fine texture). Returns the maxima's rows, columns (full
    resolution) and scores."""
    return full.boxes(query, factor * np.asarray(places), factor, rows, cols).maxima()


def full_null_peaks(full: Level, query: Query, places: np.ndarray, factor: int, rows, cols) -> np.ndarray:
    """The null's coarse peaks read at full resolution (:func:`full_scores`), best first, kept
    :data:`NULL_SPACING_PX` apart: two coarse peaks whose boxes meet may climb to one maximum,
    which counted twice would shrink the tail's spacings (and the chance it gives)."""
    ys, xs, scores = full_scores(full, query, places, factor, rows, cols)
    order = np.argsort(scores, kind="stable")[::-1]
    kept: list[int] = []
    for i in order:
        if all(max(abs(ys[i] - ys[j]), abs(xs[i] - xs[j])) > NULL_SPACING_PX for j in kept):
            kept.append(int(i))
    return scores[kept].astype(np.float64)


def surface_evidence(query: Query, peak: Peak, null: tuple[np.ndarray, float], *, rows, cols,
                     valid: tuple[int, int], rivals: int = RIVALS, full: Level | None = None) -> Evidence:
    """The evidence of a search that kept its ranking surface (``query.surface``).

    ``best`` is the surface's score within one of its pixels of the answer (0
    when nothing matched); ``rows × cols`` (half-open, full resolution) are the
    placements searched, the map's whole range when no window was given,
    ``valid`` the map's placement rows and columns, and ``null`` the null
    surface and its share (:func:`null_surface`). With the map's ``full``
    resolution level and a coarse surface, the best, the rivals and the
    null's upper tail are each read at full resolution (:func:`full_scores`),
    the best's score being the search's refined one.
    """
    fh, fw = query.shape
    centre = (peak.x + (fw - 1) / 2.0, peak.y + (fh - 1) / 2.0)
    if peak.score <= 0.0 or query.surface is None:
        return Evidence(0.0, centre)
    surface, factor, (row0, col0) = query.surface
    iy = min(max(int(round(peak.iy / factor)) - row0, 0), surface.shape[0] - 1)
    ix = min(max(int(round(peak.ix / factor)) - col0, 0), surface.shape[1] - 1)
    best = float(surface[max(iy - 1, 0):iy + 2, max(ix - 1, 0):ix + 2].max())
    h, w = query.reduced(_levels(factor)).shape
    scores, places = distinct_rivals(surface, (iy, ix), (h, w), int(rivals), places=True)
    null_places, null_scores = null_peaks(null[0], factor)
    places = places + np.array([row0, col0])
    if full is not None and factor > 1:
        best = float(peak.score)
        if len(places):
            scores = full_scores(full, query, places, factor, rows, cols)[2]
            order = np.argsort(scores, kind="stable")[::-1]
            scores, places = scores[order], places[order]
        tail = null_places[:NULL_REFINED] + np.array([row0, col0])
        null_scores = full_null_peaks(full, Query(null_view(query.template)), tail, factor, rows, cols)
    centres = np.column_stack([factor * places[:, 1] + (fw - 1) / 2.0, factor * places[:, 0] + (fh - 1) / 2.0])
    (y0, y1), (x0, x1) = rows, cols
    edge = window_edge((peak.ix, peak.iy), (x0, y0, x1 - 1, y1 - 1), limits=(valid[1] - 1, valid[0] - 1))
    return Evidence(best, centre, scores, centres, null_scores, edge, null[1])


def null_surface(query: Query, level: Level, levels: int) -> tuple[np.ndarray, float]:
    """The query turned by 180° (:func:`null_view`), scored on the placements of the surface ``query``
    kept, at ``level``: the null of :mod:`methods.locate._rules`; and the share of the null's placements
    that surface has.

    A full-resolution block (a window) narrower than :data:`NULL_MIN_SIDE`
    placements is widened to it for the null, inside the map: chance is the
    same around the window, and a tracking window of a few pixels holds too
    few null peaks to read it from.
    """
    surface, _, (row0, col0) = query.surface
    null = Query(null_view(query.template)).reduced(levels)
    rows, cols = (row0, row0 + surface.shape[0]), (col0, col0 + surface.shape[1])
    if levels == 0:
        valid = level.valid(null.shape)
        rows, cols = widened(rows, valid[0]), widened(cols, valid[1])
    scores = level.window_scores(null, rows, cols)
    return scores, surface.size / max(scores.size, 1)


def widened(bounds: tuple[int, int], limit: int) -> tuple[int, int]:
    """Half-open ``bounds`` grown about their middle to :data:`NULL_MIN_SIDE`, inside ``[0, limit)``."""
    lo, hi = bounds
    grow = max(0, NULL_MIN_SIDE - (hi - lo))
    lo, hi = lo - grow // 2, hi + grow - grow // 2
    shift = max(0, -lo) - max(0, hi - limit)
    return max(0, lo + shift), min(limit, hi + shift)


def _levels(factor: int) -> int:
    return int(factor).bit_length() - 1
