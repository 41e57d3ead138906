"""Options of the Schwartz-score methods (:mod:`methods.plugins.schwartz`): one config per feature family."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import UserError
from .._config import flag, locate_field, whole_number
from ..locate._calibration import min_null_samples
from ._feature_method import MosaicConfig

#: The thesis's crops (Tables 5.1–5.3) and Table 5.4's parts: thresholds precomputed at build.
CALIBRATE_SHAPES = ((200, 300), (120, 160), (60, 120), (80, 160))


#: Values of ``SchwartzConfig.global_search``.
GLOBAL_SEARCHES = ("auto", "whole", "index")

#: Values of ``SchwartzConfig.located_rule``.
LOCATED_RULES = ("null", "threshold")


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
    robust : bool
        Locate beyond the thesis (:class:`methods.locate.robust.Locator`):
        refine yaw and scale around the first place, try turned global
        searches when the answer does not pass the located decision, and
        set ``located`` from it. False: the thesis's locate.
    located_rule : {"null", "threshold"}
        Robust only: the located rule (:mod:`methods.locate.rules`).
        ``"null"``: every search's best peak must stand out from chance,
        read from the same search with the query turned by 180°
        (:class:`methods.locate.rules.NullRule`): nothing to calibrate, any
        query size and map or window size; two places that stand out make
        the answer ``ambiguous`` (docs/beyond-the-thesis.md, section 8).
        ``"threshold"``: the score passes a threshold set at build from a
        null distribution of survey-frame crops located away from their
        true place (the fields ``null_*`` and ``calibrate_shapes``;
        :class:`methods.locate.rules.ThresholdRule`). Maps saved with the
        retired ``"distinct"`` rule locate with ``"null"``.
    false_location_rate : float
        Robust only: accepted fraction of false locations; the located
        threshold is set at it (``"threshold"``), or it is shared among the
        searches of a locate, each tested at its share (``"null"``).
    null_queries : int
        Robust only: null samples per query shape. At least ⌈1/rate⌉ (100
        at 1 %); with exactly that many the threshold is the null's maximum,
        which a fresh false location exceeds with probability 1/(n+1) ≤ rate.
        The default, 200, halves the threshold's spread between draws of
        null crops: with 100, on the default floor the threshold of 60×120
        crops moved by as much as the gap between null and true scores
        (docs/beyond-the-thesis.md).
    null_confidence : float
        Robust only: the threshold also keeps the rate with this confidence
        in one calibration (:func:`methods.locate.calibration.tail_threshold`).
    calibrate_shapes : tuple of (int, int)
        Robust only: query shapes whose threshold ``build_map`` computes and
        saves with the map, besides whole survey frames (the pictures
        ``groundmap track`` locates); other shapes are calibrated on first use.
    null_frame_step : int
        Robust only: every how-many-th survey frame the map keeps (uint8
        gray) to cut null crops from.
    turn_degrees : tuple of float
        Robust only: evenly spaced yaw offsets tried around the first place.
    scales : tuple of float
        Robust only: evenly spaced scales tried there.
    refine_radius_px : int
        Robust only: half-width of the window searched around the first place.
    fallback_degrees : tuple of float
        Robust only: yaws of the turned global searches tried below the threshold.
    yaw_search : {"grid", "phase"}
        Robust only: how the yaw is found around the first place. ``"grid"``
        searches ``turn_degrees`` and climbs (any features); ``"phase"``
        reads it from the phase of the match (I20/|I11| features only,
        :func:`methods.locate.robust.tensor_yaw`): no search, so a query that
        passes the threshold costs one global search, for a less precise
        yaw (docs/beyond-the-thesis.md).
    any_heading : bool
        Robust only: without a tracking prior, a query that the search
        around its axes does not pass is looked for at any heading
        (:mod:`methods.locate.any_heading`: keypoints propose places and
        yaws, the Schwartz score verifies them).
    global_search : {"auto", "whole", "index"}
        How a locate without a tracking prior searches. ``"whole"``: every
        placement of the map (coarse-to-fine); ``"index"``: the map's place
        index (:mod:`methods.plugins.place_index`) proposes a few places and
        each is searched in a window, so the cost does not grow with the
        map; ``"auto"``: the index on a map read in tiles (a large map,
        :data:`methods.map.LAZY_BYTES`), else the whole map.
    """

    coarse_levels: int = locate_field(2)
    candidates: int = locate_field(4)
    robust: bool = False
    located_rule: str = "null"
    false_location_rate: float = locate_field(0.01)
    null_queries: int = locate_field(200)
    null_confidence: float = locate_field(0.9)
    calibrate_shapes: tuple = CALIBRATE_SHAPES
    null_frame_step: int = 1
    turn_degrees: tuple = locate_field((-2.0, 0.0, 2.0))
    scales: tuple = locate_field((0.98, 1.0, 1.02))
    refine_radius_px: int = locate_field(6)
    fallback_degrees: tuple = locate_field((-3.0, 3.0))
    yaw_search: str = locate_field("grid")
    any_heading: bool = locate_field(False)
    global_search: str = locate_field("auto")

    def __post_init__(self):
        super().__post_init__()
        if self.global_search not in GLOBAL_SEARCHES:
            raise UserError(f"global_search={self.global_search!r}: choose one of {', '.join(GLOBAL_SEARCHES)}")
        for name, low, high in (("coarse_levels", 0, 4), ("candidates", 1, 1000), ("null_frame_step", 1, 1000),
                                ("refine_radius_px", 0, 64)):
            whole_number(name, getattr(self, name), low, high)
        if self.located_rule == "distinct":   # a map saved before the null rule replaced it
            object.__setattr__(self, "located_rule", "null")
        if self.located_rule not in LOCATED_RULES:
            raise UserError(f"located_rule={self.located_rule!r}: choose one of {', '.join(LOCATED_RULES)}")
        if self.yaw_search not in ("grid", "phase"):
            raise UserError(f"yaw_search={self.yaw_search!r}: choose grid or phase")
        flag("robust", self.robust)
        if not 0.0 < self.false_location_rate < 1.0:
            raise UserError(f"false_location_rate={self.false_location_rate!r}: need a fraction in (0, 1)")
        if not 0.0 < self.null_confidence < 1.0:
            raise UserError(f"null_confidence={self.null_confidence!r}: need a probability in (0, 1)")
        fewest = min_null_samples(self.false_location_rate)
        if whole_number("null_queries", self.null_queries, 1) < fewest:
            raise UserError(f"null_queries={self.null_queries!r}: need at least {fewest} to show a "
                            f"false-location rate of {self.false_location_rate}")
        try:   # JSON (a saved map's config) turns tuples into lists: normalise back
            shapes = tuple((int(h), int(w)) for h, w in self.calibrate_shapes)
            grids = {name: tuple(float(v) for v in getattr(self, name))
                     for name in ("turn_degrees", "scales", "fallback_degrees")}
        except (TypeError, ValueError) as exc:
            raise UserError(f"calibrate_shapes/turn_degrees/scales/fallback_degrees: {exc}; need "
                            "[[H, W], ...] and lists of numbers") from exc
        if any(h < 8 or w < 8 for h, w in shapes):
            raise UserError(f"calibrate_shapes={shapes}: every shape needs at least 8×8 px")
        for name in ("turn_degrees", "scales"):
            grid = grids[name]
            if not grid or any(b <= a for a, b in zip(grid, grid[1:])):
                raise UserError(f"{name}={grid}: need a non-empty increasing list")
        if min(grids["scales"]) <= 0:
            raise UserError(f"scales={grids['scales']}: need positive factors")
        object.__setattr__(self, "calibrate_shapes", shapes)
        for name, grid in grids.items():
            object.__setattr__(self, name, grid)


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

    coarse_levels: int = locate_field(1)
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
