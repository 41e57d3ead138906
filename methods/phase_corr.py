"""Phase correlation (Kuglin–Hines) as a baseline for mosaicing and for locating.

The map is the survey's gray frames, each normalized to zero mean and unit
variance, mosaiced with pair offsets from phase correlation of the common
area instead of the Schwartz score. Zero mean matters: uncovered map pixels
are 0, so the edge of the covered area is no brighter or darker than the
floor and does not correlate with every query.

A query, normalized the same way, is located at the peak of the
phase-correlation surface over the whole map or over a tracking window: the
cross-power spectrum keeps only its phase, so every frequency votes equally.
The score is the peak height, which is small for a small query over a large
map; the confidence compares it with the next distinct peak.
"""

from __future__ import annotations

import numpy as np

from .estimate import Estimate
from .features import normalize_gray
from .groundmap import GroundMap
from .mosaic_method import MosaicMethod, estimate_from_peak, search_window
from .registry import register
from .similarity import find_peak, phase_correlation_surface


@register
class PhaseCorr(MosaicMethod):
    name = "phase_corr"
    description = "zero-mean gray map mosaiced and searched by phase correlation (Kuglin-Hines)"
    pair_score = "phase"

    def features(self, gray):
        return normalize_gray(gray, mean=0.0, std=1.0)

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None) -> Estimate:
        self.check_map(gmap)
        gray = self.query_gray(image)
        if gray is None:
            return Estimate.not_located()
        window = search_window(gmap.shape, gray.shape, near, radius_px)
        if window is None:
            return Estimate.not_located()
        x0, y0, x1, y1 = window
        h, w = gray.shape
        surface = phase_correlation_surface(gmap.features[y0:y1 + h, x0:x1 + w], self.features(gray))
        return estimate_from_peak(find_peak(surface).shifted(x0, y0), gray.shape)
