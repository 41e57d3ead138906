"""Options of the Schwartz-score methods (:mod:`methods.plugins._schwartz`): one config per feature family.

Every Schwartz method reads all the option groups of :mod:`methods._options`
(the mosaic, the search, and with ``robust`` the refinement, the rule and
its calibration) and its features' own fields.
"""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import UserError
from .._config import flag, locate_field, options
from .._options import CalibrationOptions, RobustOptions, RuleOptions, SearchOptions
from ._feature_method import MosaicConfig

#: Values of ``SchwartzConfig.global_search``.
GLOBAL_SEARCHES = ("auto", "whole", "index")


@dataclass(frozen=True)
class SchwartzConfig(MosaicConfig):
    """Options of every Schwartz-score method.

    Attributes
    ----------
    mosaicing : MosaicOptions
        How the survey is mosaiced (:class:`methods.plugins._feature_method.MosaicConfig`).
    search : SearchOptions
        The coarse-to-fine search.
    refine : RobustOptions
        The robust refinement (``robust`` only).
    rule : RuleOptions
        The located rule's rate and the threshold's calibration samples (``robust`` only).
    calibration : CalibrationOptions
        Which located rule, and what the map keeps for the threshold (``robust`` only).
    robust : bool
        Locate beyond the thesis (:class:`methods.locate._robust.Locator`):
        refine yaw and scale around the first place, try turned global
        searches when the answer does not pass the located decision, and
        set ``located`` from it. False: the thesis's locate.
    global_search : {"auto", "whole", "index"}
        How a locate without a tracking prior searches. ``"whole"``: every
        placement of the map (coarse-to-fine); ``"index"``: the map's place
        index (:mod:`methods.plugins._place_index`) proposes a few places and
        each is searched in a window, so the cost does not grow with the
        map; ``"auto"``: the index on a map read in tiles (a large map,
        :data:`methods._map.LAZY_BYTES`), else the whole map.
    """

    search: SearchOptions = options(SearchOptions)
    refine: RobustOptions = options(RobustOptions)
    rule: RuleOptions = options(RuleOptions)
    calibration: CalibrationOptions = options(CalibrationOptions)
    robust: bool = False
    global_search: str = locate_field("auto")

    def __post_init__(self):
        flag("robust", self.robust)
        if self.global_search not in GLOBAL_SEARCHES:
            raise UserError(f"global_search={self.global_search!r}: choose one of {', '.join(GLOBAL_SEARCHES)}")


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

    search: SearchOptions = options(SearchOptions, coarse_levels=1)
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
