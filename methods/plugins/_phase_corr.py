"""Phase correlation (Kuglin–Hines) as a baseline for mosaicing and for locating.

The map is the survey's gray frames, each normalized to zero mean and unit
variance, mosaiced with pair offsets from phase correlation of the common
area instead of the Schwartz score. Zero mean matters: uncovered map pixels
are 0, so the edge of the covered area is no brighter or darker than the
floor and does not correlate with every query.

A query, normalized the same way, is located at the peak of the
phase-correlation surface: the cross-power spectrum keeps only its phase, so
every frequency votes equally. The map's spectrum is computed once per map
(:class:`PhaseSearcher`, kept in ``gmap.cache``), so a query costs its own
spectrum and one inverse transform. The whole-map search runs
coarse-to-fine: phase correlation on the map halved ``coarse_levels`` times
picks the best few distinct peaks, each refined at full resolution by phase
correlation of the query with the small map window around it. A tracking
window with few placements is correlated at full resolution directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from .._config import options
from .._estimate import Estimate
from .._map import GroundMap
from .._options import SearchOptions
from .._registry import register
from ..core._features import normalize_gray
from ..core._peaks import Peak, candidate_places, find_peak
from ..core._pyramid import MIN_COARSE_SIDE, reduce
from ..core._scores import fft_shape, fft_workers, hann_window, phase_correlation_surface, spectrum, whiten
from ..core._search import EXHAUSTIVE_PLACEMENTS
from ..locate._pipeline import LocatePipeline, Query
from ..locate._rules import BestPeakRule
from ._feature_method import MosaicConfig, MosaicMethod

#: Radius (px, Chebyshev) that separates distinct peaks, as in ``find_peak``.
EXCLUSION_PX = 8


@dataclass(frozen=True)
class PhaseCorrConfig(MosaicConfig):
    """The mosaic and the coarse-to-fine search (:class:`methods._options.SearchOptions`), for phase correlation.

    Whitening gives every frequency the same weight, so each halving of the
    coarse level drops three quarters of the frequencies that vote and
    halves the surface's peak-to-noise ratio: the map is halved once (the
    thesis's smallest 60×120 crops keep 30×60 px there). Refining a
    candidate costs one FFT of a window barely larger than the query, far
    less than the coarse search, so 8 candidates are refined.
    """

    search: SearchOptions = options(SearchOptions, coarse_levels=1, candidates=8)


class PhaseSearcher:
    """Phase correlation of queries over one map, with the map's coarse spectrum precomputed.

    Parameters
    ----------
    image : (H, W) ndarray of float32
        The map's zero-mean feature image.
    levels : int
        How many times the coarse level halves the map (0 = full resolution
        only).

    Notes
    -----
    Pickling keeps only the image and ``levels``; the spectrum is rebuilt on
    unpickling (the bench ships maps to worker processes).
    """

    def __init__(self, image: np.ndarray, *, levels: int):
        self.image = np.ascontiguousarray(image, dtype=np.float32)
        self.levels = int(levels)
        self._build()

    def _build(self) -> None:
        self._coarse = reduce(self.image, self.levels) if self.levels else None
        if self._coarse is not None:
            self._fft_shape = fft_shape(self._coarse.shape)
            self._spectrum = spectrum(self._coarse, self._fft_shape)

    def __getstate__(self) -> dict:
        return {"image": self.image, "levels": self.levels}

    def __setstate__(self, state: dict) -> None:
        self.image, self.levels = state["image"], state["levels"]
        self._build()

    def coarse_surface(self, template: np.ndarray) -> np.ndarray:
        """Phase-correlation surface of ``template`` (full resolution) over the coarse map.

        The same values as ``phase_correlation_surface(coarse map, reduced
        template)``, from the cached map spectrum.
        """
        small = reduce(template, self.levels)
        centred = (small - small.mean()) * hann_window(small.shape)
        product = spectrum(centred.astype(np.float32, copy=False), self._fft_shape)
        np.conjugate(product, out=product)
        product = whiten(np.multiply(product, self._spectrum, out=product))
        surface = sfft.irfft2(product, s=self._fft_shape, workers=fft_workers(self._fft_shape))
        rows, cols = self._coarse.shape[0] - small.shape[0] + 1, self._coarse.shape[1] - small.shape[1] + 1
        return np.maximum(surface[:rows, :cols], 0.0)

    def window_peak(self, template: np.ndarray, window) -> Peak:
        """Peak of the full-resolution surface over the map area covered by placements ``window``."""
        x0, y0, x1, y1 = window
        h, w = template.shape
        surface = phase_correlation_surface(self.image[y0:y1 + h, x0:x1 + w], template)
        return find_peak(surface, exclusion_px=EXCLUSION_PX).shifted(x0, y0)

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the map."""
        return self.image.shape

    def locate(self, template: np.ndarray, *, window=None, coarse: bool = True, candidates: int = 4) -> Peak:
        """Best top-left placement of ``template`` among ``window = (x0, y0, x1, y1)`` (inclusive;
        default every placement in the map), as :class:`methods.core._protocol.Searcher` asks.

        Coarse-to-fine (``coarse`` and ``levels`` > 0) unless the window has at most
        :data:`methods.core._search.EXHAUSTIVE_PLACEMENTS` placements or the
        reduced template would be smaller than
        :data:`methods.core._search.MIN_COARSE_SIDE`; then the window is
        correlated at full resolution at once. Coarse-to-fine, ``second`` is
        the best other refined candidate more than :data:`EXCLUSION_PX` away.
        """
        if window is None:
            window = (0, 0, self.image.shape[1] - template.shape[1], self.image.shape[0] - template.shape[0])
        x0, y0, x1, y1 = window
        factor = 2 ** self.levels
        if (not coarse or self._coarse is None or min(template.shape) < MIN_COARSE_SIDE * factor
                or (x1 - x0 + 1) * (y1 - y0 + 1) <= EXHAUSTIVE_PLACEMENTS):
            return self.window_peak(template, window)
        # Coarse placements whose full-resolution equivalent lies in the window.
        cx0, cy0 = -(-x0 // factor), -(-y0 // factor)
        surface = self.coarse_surface(template)[cy0:y1 // factor + 1, cx0:x1 // factor + 1]
        if surface.size == 0:  # a window thinner than a coarse pixel
            return self.window_peak(template, window)
        margin = factor + 2  # a coarse peak is within a coarse pixel of the full-resolution one
        refined = []
        for cy, cx in candidate_places(surface, candidates, max(2, math.ceil(EXCLUSION_PX / factor))):
            x, y = round(factor * (cx0 + cx)), round(factor * (cy0 + cy))
            box = (max(x - margin, x0), max(y - margin, y0), min(x + margin, x1), min(y + margin, y1))
            refined.append(self.window_peak(template, box))
        refined = [p for p in refined if p.score > 0]
        if not refined:
            return Peak.none()
        best = max(refined, key=lambda p: p.score)
        others = [p.score for p in refined
                  if max(abs(p.ix - best.ix), abs(p.iy - best.iy)) > EXCLUSION_PX]
        return Peak(best.x, best.y, best.score, max([best.second, *others]), best.ix, best.iy)


@register
class PhaseCorr(MosaicMethod):
    name = "phase_corr"
    description = "zero-mean gray map mosaiced and searched by phase correlation (Kuglin-Hines)"
    pair_score = "phase"
    Config = PhaseCorrConfig

    def features(self, gray):
        return normalize_gray(gray, mean=0.0, std=1.0)

    def searcher(self, gmap: GroundMap) -> PhaseSearcher:
        """The map's searcher, built on first use and kept in ``gmap.cache``."""
        key = ("phase_searcher", self.config.search.coarse_levels)
        if key not in gmap.cache:
            gmap.cache[key] = PhaseSearcher(gmap.features, levels=self.config.search.coarse_levels)
        return gmap.cache[key]

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None,
               candidates: int = 1) -> Estimate:
        """The best phase-correlation peak, the thesis's best-peak rule (a tracking window's edge excepted)."""
        found = self.query_and_window(gmap, image, near, radius_px)
        if found is None:
            return Estimate.not_located()
        query = Query(found[0], found[1], gmap.shape, self.features, tracked=near is not None)
        pipeline = LocatePipeline(self.searcher(gmap), BestPeakRule(), candidates=self.config.search.candidates)
        return pipeline.locate(query).answer_as_candidates(candidates)
