"""What a search offers the located rule: its best, the places that could be copies, and its size.

:func:`surface_evidence` reads it from the surface a search ranked its places
on (:class:`methods.core.levels.Query` keeps it), at no extra search: the
best's full-resolution score, how many placements the search covered, the
query's power spectrum (:func:`power_grid`: what its chance scale is read
from, :func:`chance_scale`), and the
distinct rivals that score within a true match's spread of the best (the
rule says how far, from the map's model of a true match). On a coarse
surface only those few rivals are read again at full resolution. Chance
itself is not read from the search: the map's chance model
(:mod:`methods.locate.chance_model`) was learned when the map was built.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from .levels import Level, Query
from .peaks import Peak, distinct_rivals

#: Rivals of the best looked at (the copies an ``ambiguous`` answer can list come from them).
RIVALS = 16
#: Rivals read again at full resolution, at most (those within the true-match spread of the best).
REREAD = 8
#: Side of the frequency grid a template's power spectrum is compared on (:func:`power_grid`).
POWER_SIDE = 32


@dataclass(frozen=True)
class Evidence:
    """What one search offers the located rule.

    Attributes
    ----------
    best : float
        Score of the best place (full resolution: the search's refined answer).
    place : (float, float)
        Map-pixel centre of the best place (the search's answer).
    rivals : ndarray
        Full-resolution scores of the distinct rivals that score within the
        rule's copy margin of the best, best first.
    rival_places : ndarray
        Their map-pixel centres, (K, 2) as (x, y).
    at_edge : bool
        The best lies on an edge of the search window that the map's border does not set.
    placements : int
        Placements the search covered (its chance grows with them).
    power : ndarray
        The template's power spectrum on a common grid (:func:`power_grid`),
        from which the map's model reads its chance scale.
    shape : (int, int)
        The template's size.
    """

    best: float
    place: tuple[float, float]
    rivals: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rival_places: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    at_edge: bool = False
    placements: int = 1
    power: np.ndarray | None = None
    shape: tuple[int, int] = (1, 1)


def chance_z(scores) -> np.ndarray:
    """``−log(1 − s²)`` of Schwartz scores: exponentially distributed for chance matches."""
    s = np.clip(np.asarray(scores, np.float64), 0.0, 1.0 - 1e-12)
    return -np.log1p(-s * s)


def power_grid(template: np.ndarray, side: int = POWER_SIDE) -> np.ndarray:
    """The template's power spectrum on a ``side × side`` grid of frequencies (cycles per pixel from
    −½ to ½, zero in the middle), each cell the mean power of the frequencies in it, so that
    templates of any size compare (:func:`chance_scale`)."""
    t = np.asarray(template)
    power = np.abs(np.fft.fft2(t.astype(np.complex64 if t.dtype.kind == "c" else np.float32))) ** 2
    shifted = np.fft.fftshift(power).astype(np.float32)
    return cv2.resize(shifted, (side, side), interpolation=cv2.INTER_AREA).astype(np.float64)


def chance_scale(power: np.ndarray, floor: np.ndarray, pixels: int) -> float:
    """The scale of ``z = −log(1 − s²)`` of chance matches of a template of ``pixels`` pixels with
    power grid ``power`` (:func:`power_grid`) on a floor whose patches have the mean power grid ``floor``.

    The normalized correlation of a template (power ``P`` per frequency) with
    unrelated texture (power ``S``) has ``E s² = ΣPS/(ΣP·ΣS)`` over the
    template's own ``pixels`` frequencies (on the common grid of ``G²`` cells:
    ``G²/pixels`` times the grid's sums), and ``s²`` is about Beta(1, n − 1) with
    ``n = 1/E s²``, so ``z`` is exponential of scale ``1/(n − 1)``: a smooth
    template, or one whose power lies where the floor's does, scores high by
    chance; noise in the query, where the floor has no power, does not.
    """
    total = float(power.sum()) * float(floor.sum())
    if total <= 0.0:
        return 0.0
    mean_s2 = power.size / max(pixels, 1) * float((power * floor).sum()) / total
    return 1.0 / max(1.0 / max(mean_s2, 1e-12) - 1.0, 1.0)


def full_scores(full: Level, query: Query, places: np.ndarray, factor: int, rows, cols):
    """The best full-resolution score within one coarse pixel of each coarse placement (rows, columns
    of a level ``factor`` times coarser), inside the searched ``rows × cols``: a peak read at the
    resolution the best's score is read at. Returns the maxima's rows, columns (full resolution) and
    scores."""
    return full.boxes(query, factor * np.asarray(places), factor, rows, cols).maxima()


def surface_evidence(query: Query, peak: Peak, *, rows, cols, valid: tuple[int, int], margin=None,
                     full: Level | None = None, rivals: int = RIVALS) -> Evidence:
    """The evidence of a search that kept its ranking surface (``query.surface``).

    ``best`` is the search's full-resolution score (0 when nothing matched);
    ``rows × cols`` (half-open, full resolution) are the placements searched,
    the map's whole range when no window was given, ``valid`` the map's
    placement rows and columns. Rivals are the surface's distinct peaks whose
    ``z`` lies within ``margin(levels)`` of the best's on that surface (a true
    match's spread at the surface's level: only those could be a copy; every
    rival when ``margin`` is None); on a coarse surface, with
    the map's ``full`` level, the best :data:`REREAD` of them are read again at
    full resolution (:func:`full_scores`), where the best's score is read.
    """
    fh, fw = query.shape
    centre = (peak.x + (fw - 1) / 2.0, peak.y + (fh - 1) / 2.0)
    placements = max(1, (rows[1] - rows[0]) * (cols[1] - cols[0]))
    if peak.score <= 0.0 or query.surface is None:
        return Evidence(0.0, centre, placements=placements, shape=(fh, fw))
    surface, factor, (row0, col0) = query.surface
    iy = min(max(int(round(peak.iy / factor)) - row0, 0), surface.shape[0] - 1)
    ix = min(max(int(round(peak.ix / factor)) - col0, 0), surface.shape[1] - 1)
    ranked = float(surface[max(iy - 1, 0):iy + 2, max(ix - 1, 0):ix + 2].max()) if factor > 1 else float(peak.score)
    h, w = query.reduced(_levels(factor)).shape
    scores, places = distinct_rivals(surface, (iy, ix), (h, w), int(rivals), places=True)
    spread = np.inf if margin is None else float(margin(_levels(factor)))
    near = chance_z(scores) >= chance_z([ranked])[0] - spread
    scores, places = scores[near][:REREAD], places[near][:REREAD] + np.array([row0, col0])
    if full is not None and factor > 1 and len(places):
        ys, xs, scores = full_scores(full, query, places, factor, rows, cols)
        order = np.argsort(scores, kind="stable")[::-1]
        scores, places, factor = scores[order], np.column_stack([ys, xs])[order], 1
    centres = np.column_stack([factor * places[:, 1] + (fw - 1) / 2.0, factor * places[:, 0] + (fh - 1) / 2.0])
    return Evidence(float(peak.score), centre, scores.astype(np.float64), centres.reshape(-1, 2),
                    on_edge(peak, rows, cols, valid), placements, power_grid(query.template), (fh, fw))


def on_edge(peak: Peak, rows, cols, valid: tuple[int, int]) -> bool:
    """Whether the best placement lies on an edge of the searched ``rows × cols`` (half-open) that the
    map's border (``valid`` placement rows and columns) does not set: scores rise towards the true
    place, so when it lies outside the window the best placement inside is the one nearest to it."""
    (y0, y1), (x0, x1) = rows, cols
    return bool((peak.ix <= x0 and x0 > 0) or (peak.iy <= y0 and y0 > 0)
                or (peak.ix >= x1 - 1 and x1 < valid[1]) or (peak.iy >= y1 - 1 and y1 < valid[0]))


def _levels(factor: int) -> int:
    return int(factor).bit_length() - 1
