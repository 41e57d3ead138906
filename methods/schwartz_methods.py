"""The thesis's five map types, matched by the Schwartz score (Sections 4.3–4.4).

| name        | features of a frame and of a query         | boundaries per column |
| ----------- | ------------------------------------------ | --------------------- |
| ``gray9``     | gray normalized to a common mean and std   | 9 (every other stop)  |
| ``gray17``    | gray normalized to a common mean and std   | 17 (every stop)       |
| ``log``       | LoG-enhanced gray (σ 0.25, 5×5)            | 17                    |
| ``i20_angle`` | angle of the orientation tensor I20 (real) | 17                    |
| ``i20_ratio`` | I20 / I11 (complex Schwartz score)         | 17                    |

Each map is mosaiced in its own features (pairs placed by the best Schwartz
score of the common area), and a query is located by the best Schwartz score
of its features over the whole map or over a tracking window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datasets.errors import UserError

from .estimate import Estimate
from .features import i20_angle, i20_ratio, log_enhance, normalize_gray
from .groundmap import GroundMap
from .mosaic_method import MosaicConfig, MosaicMethod, estimate_from_peak, search_window
from .registry import register
from .search import MapSearcher


@dataclass(frozen=True)
class SchwartzConfig(MosaicConfig):
    """Options of every Schwartz-score method.

    Attributes
    ----------
    coarse_levels : int
        The whole-map search first scores a map halved this many times, then
        refines the best candidates at full resolution (as the thesis shrank
        its map to save time, Section 4.4, but the answer keeps full
        resolution); 0 scores every placement at full resolution.
    candidates : int
        How many coarse peaks are refined.
    """

    coarse_levels: int = 2
    candidates: int = 4

    def __post_init__(self):
        super().__post_init__()
        for name, low, high in (("coarse_levels", 0, 4), ("candidates", 1, 1000)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise UserError(f"{name}={value!r}: need a whole number in {low}..{high}")


@dataclass(frozen=True)
class GrayConfig(SchwartzConfig):
    """Gray-value normalization to a common mean and standard deviation (eqs. 4.4–4.6)."""

    norm_mean: float = 128.0
    norm_std: float = 48.0


@dataclass(frozen=True)
class LogConfig(SchwartzConfig):
    """LoG enhancement (eq. 4.3; the thesis chose σ = 0.25 and a 5×5 kernel, Section 4.3.1).

    The enhanced image is sharp, so the coarse search halves the map only once.
    """

    coarse_levels: int = 1
    log_sigma: float = 0.25
    log_size: int = 5


@dataclass(frozen=True)
class OrientationConfig(SchwartzConfig):
    """Orientation tensor scales: derivative ``sigma1``, averaging ``sigma2`` (eqs. 4.18–4.21)."""

    sigma1: float = 1.0
    sigma2: float = 2.5


@dataclass(frozen=True)
class RatioConfig(OrientationConfig):
    """``eps`` regularises I20/I11 in flat areas, relative to the frame's mean I11."""

    eps: float = 1e-3


class SchwartzMethod(MosaicMethod):
    """Locate a query by the best Schwartz score of its features over the feature map."""

    Config = SchwartzConfig

    def searcher(self, gmap: GroundMap) -> MapSearcher:
        """The map's searcher (spectra, energy sums), built on first use and kept in ``gmap.cache``."""
        key = ("searcher", self.config.coarse_levels)
        if key not in gmap.cache:
            gmap.cache[key] = MapSearcher(gmap.features, levels=self.config.coarse_levels)
        return gmap.cache[key]

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None) -> Estimate:
        self.check_map(gmap)
        gray = self.query_gray(image)
        if gray is None:
            return Estimate.not_located()
        window = search_window(gmap.shape, gray.shape, near, radius_px)
        if window is None:
            return Estimate.not_located()
        peak = self.searcher(gmap).locate(self.features(gray), window=window,
                                          coarse=self.config.coarse_levels > 0,
                                          candidates=self.config.candidates)
        return estimate_from_peak(peak, gray.shape)


class _GrayMethod(SchwartzMethod):
    Config = GrayConfig

    def features(self, gray):
        return normalize_gray(gray, mean=self.config.norm_mean, std=self.config.norm_std)


@register
class Gray9(_GrayMethod):
    name = "gray9"
    description = "gray-normalized map, 9 boundaries per column (every other stop); Schwartz score"
    every_other = True


@register
class Gray17(_GrayMethod):
    name = "gray17"
    description = "gray-normalized map, 17 boundaries per column (every stop); Schwartz score"


@register
class Log(SchwartzMethod):
    name = "log"
    description = "LoG-enhanced gray map (sigma 0.25, 5x5), 17 boundaries per column; Schwartz score"
    Config = LogConfig

    def features(self, gray):
        return log_enhance(gray, sigma=self.config.log_sigma, size=self.config.log_size)


@register
class I20Angle(SchwartzMethod):
    name = "i20_angle"
    description = "orientation map: angle of the orientation tensor I20; real Schwartz score"
    Config = OrientationConfig

    def features(self, gray):
        return i20_angle(gray, sigma1=self.config.sigma1, sigma2=self.config.sigma2)


@register
class I20Ratio(SchwartzMethod):
    name = "i20_ratio"
    description = "orientation map: I20/I11 (complex orientation tensor); complex Schwartz score"
    Config = RatioConfig

    def features(self, gray):
        return i20_ratio(gray, sigma1=self.config.sigma1, sigma2=self.config.sigma2, eps=self.config.eps)
