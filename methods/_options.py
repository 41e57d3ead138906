"""A method's options in groups, one concern each, each tagged build-time or locate-time.

A method's config holds the groups it reads (:func:`methods._config.options`)
beside its own fields (its features): the Schwartz family all of them,
``phase_corr`` the mosaic and the search, ``orb`` the mosaic. Options are
written flat (``coarse_levels=1``): each name is unique, so it finds its group
(:func:`methods._config.flat_fields`).

| group                  | stage  | options |
| ---------------------- | ------ | ------- |
| :class:`MosaicOptions` | build  | mosaic, stop_search_px, column_search_px, min_overlap |
| :class:`SearchOptions` | locate | coarse_levels, candidates |
| :class:`RobustOptions` | locate | turn_degrees, scales, refine_radius_px, fallback_degrees, yaw_search, any_heading |
| :class:`RuleOptions`   | locate | false_location_rate, null_queries, null_confidence |
| :class:`CalibrationOptions` | build | located_rule, calibrate_shapes, null_frame_step |
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..errors import UserError
from ._config import BUILD, LOCATE, flag, whole_number
from .locate._calibration import min_null_samples

#: Mosaicing strategies (:data:`methods.plugins._feature_method.MOSAICS`): the thesis's column-by-column
#: chain, or every overlapping pair solved at once (:mod:`methods.mosaic._pipeline`).
MOSAIC_STRATEGIES = ("sequential", "global")
#: The thesis's crops (Tables 5.1–5.3) and Table 5.4's parts: thresholds precomputed at build.
CALIBRATE_SHAPES = ((200, 300), (120, 160), (60, 120), (80, 160))
#: Values of ``located_rule``.
LOCATED_RULES = ("null", "threshold")


@dataclass(frozen=True)
class MosaicOptions:
    """How the survey is mosaiced (build-time).

    Attributes
    ----------
    mosaic : str
        Mosaicing strategy: ``"sequential"`` (the thesis's column by column) or
        ``"global"`` (every overlapping pair registered, all placements solved at once).
    stop_search_px : int
        Half-width (px) of the search around the nominal stop step when
        matching successive stops of a column.
    column_search_px : int
        Half-width (px) of the search around the nominal column step when
        merging neighbouring columns.
    min_overlap : float
        Smallest common area a pair match may use, as a fraction of the
        nominal overlap (a tiny common area scores high by chance).
    """

    stage: ClassVar[str] = BUILD
    mosaic: str = "sequential"
    stop_search_px: int = 16
    column_search_px: int = 24
    min_overlap: float = 0.5

    def __post_init__(self):
        if self.mosaic not in MOSAIC_STRATEGIES:
            raise UserError(f"mosaic={self.mosaic!r}: unknown mosaicing strategy; "
                            f"choose one of {', '.join(MOSAIC_STRATEGIES)}")
        for name in ("stop_search_px", "column_search_px"):
            whole_number(name, getattr(self, name), 0)
        if not 0.0 < self.min_overlap <= 1.0:
            raise UserError(f"min_overlap={self.min_overlap!r}: need a fraction in (0, 1]")


@dataclass(frozen=True)
class SearchOptions:
    """The coarse-to-fine search (locate-time).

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

    stage: ClassVar[str] = LOCATE
    coarse_levels: int = 2
    candidates: int = 4

    def __post_init__(self):
        whole_number("coarse_levels", self.coarse_levels, 0, 4)
        whole_number("candidates", self.candidates, 1, 1000)


def _numbers(name: str, values) -> tuple[float, ...]:
    """A list of numbers as a tuple of floats (JSON, a saved map's config, turns tuples into lists)."""
    try:
        return tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise UserError(f"{name}={values!r}: need a list of numbers ({exc})") from exc


@dataclass(frozen=True)
class RobustOptions:
    """The robust refinement (:class:`methods.locate._robust.RobustRefine`; locate-time; with ``robust``).

    Attributes
    ----------
    turn_degrees : tuple of float
        Evenly spaced yaw offsets tried around the first place.
    scales : tuple of float
        Evenly spaced scales tried there.
    refine_radius_px : int
        Half-width of the window searched around the first place.
    fallback_degrees : tuple of float
        Yaws of the turned global searches tried while nothing passes.
    yaw_search : {"grid", "phase"}
        How the yaw is found around the first place. ``"grid"`` searches
        ``turn_degrees`` and climbs (any features); ``"phase"`` reads it from
        the phase of the match (I20/|I11| features only,
        :func:`methods.locate._robust.tensor_yaw`): no search, so a query that
        passes costs one global search, for a less precise yaw
        (docs/beyond-the-thesis.md).
    any_heading : bool
        Without a tracking prior, a query that the search around its axes
        does not pass is looked for at any heading
        (:mod:`methods.locate._any_heading`: keypoints propose places and
        yaws, the Schwartz score verifies them).
    """

    stage: ClassVar[str] = LOCATE
    turn_degrees: tuple = (-2.0, 0.0, 2.0)
    scales: tuple = (0.98, 1.0, 1.02)
    refine_radius_px: int = 6
    fallback_degrees: tuple = (-3.0, 3.0)
    yaw_search: str = "grid"
    any_heading: bool = False

    def __post_init__(self):
        whole_number("refine_radius_px", self.refine_radius_px, 0, 64)
        if self.yaw_search not in ("grid", "phase"):
            raise UserError(f"yaw_search={self.yaw_search!r}: choose grid or phase")
        flag("any_heading", self.any_heading)
        for name in ("turn_degrees", "scales", "fallback_degrees"):
            object.__setattr__(self, name, _numbers(name, getattr(self, name)))
        for name in ("turn_degrees", "scales"):
            grid = getattr(self, name)
            if not grid or any(b <= a for a, b in zip(grid, grid[1:])):
                raise UserError(f"{name}={grid}: need a non-empty increasing list")
        if min(self.scales) <= 0:
            raise UserError(f"scales={self.scales}: need positive factors")


@dataclass(frozen=True)
class RuleOptions:
    """The located rule's rate, and the calibration's samples (locate-time; with ``robust``).

    Attributes
    ----------
    false_location_rate : float
        Accepted fraction of false locations; the located threshold is set
        at it (``located_rule="threshold"``), or it is shared among the
        searches of a locate, each tested at its share (``"null"``).
    null_queries : int
        Threshold rule: null samples per query shape. At least ⌈1/rate⌉ (100
        at 1 %); with exactly that many the threshold is the null's maximum,
        which a fresh false location exceeds with probability 1/(n+1) ≤ rate.
        The default, 200, halves the threshold's spread between draws of
        null crops: with 100, on the default floor the threshold of 60×120
        crops moved by as much as the gap between null and true scores
        (docs/beyond-the-thesis.md).
    null_confidence : float
        Threshold rule: the threshold also keeps the rate with this
        confidence in one calibration (:func:`methods.locate._calibration.tail_threshold`).
    """

    stage: ClassVar[str] = LOCATE
    false_location_rate: float = 0.01
    null_queries: int = 200
    null_confidence: float = 0.9

    def __post_init__(self):
        if not 0.0 < self.false_location_rate < 1.0:
            raise UserError(f"false_location_rate={self.false_location_rate!r}: need a fraction in (0, 1)")
        if not 0.0 < self.null_confidence < 1.0:
            raise UserError(f"null_confidence={self.null_confidence!r}: need a probability in (0, 1)")
        fewest = min_null_samples(self.false_location_rate)
        if whole_number("null_queries", self.null_queries, 1) < fewest:
            raise UserError(f"null_queries={self.null_queries!r}: need at least {fewest} to show a "
                            f"false-location rate of {self.false_location_rate}")


@dataclass(frozen=True)
class CalibrationOptions:
    """Which located rule, and what the map keeps to calibrate it (build-time; with ``robust``).

    Attributes
    ----------
    located_rule : {"null", "threshold"}
        ``"null"``: every search's best peak must stand out from chance,
        read from the same search with the query turned by 180°
        (:class:`methods.locate._rules.NullRule`): nothing to calibrate, any
        query size and map or window size; two places that stand out make
        the answer ``ambiguous`` (docs/beyond-the-thesis.md, section 8).
        ``"threshold"``: the score passes a threshold set at build from a
        null distribution of survey-frame crops located away from their
        true place (:class:`methods.locate._rules.ThresholdRule`). Maps saved
        with the retired ``"distinct"`` rule locate with ``"null"``.
    calibrate_shapes : tuple of (int, int)
        Query shapes whose threshold ``build_map`` computes and saves with
        the map, besides whole survey frames (the pictures ``groundmap
        track`` locates); other shapes are calibrated on first use.
    null_frame_step : int
        Every how-many-th survey frame the map keeps (uint8 gray) to cut
        null crops from.
    """

    stage: ClassVar[str] = BUILD
    located_rule: str = "null"
    calibrate_shapes: tuple = CALIBRATE_SHAPES
    null_frame_step: int = 1

    def __post_init__(self):
        whole_number("null_frame_step", self.null_frame_step, 1, 1000)
        if self.located_rule == "distinct":   # a map saved before the null rule replaced it
            object.__setattr__(self, "located_rule", "null")
        if self.located_rule not in LOCATED_RULES:
            raise UserError(f"located_rule={self.located_rule!r}: choose one of {', '.join(LOCATED_RULES)}")
        try:   # JSON (a saved map's config) turns tuples into lists: normalise back
            shapes = tuple((int(h), int(w)) for h, w in self.calibrate_shapes)
        except (TypeError, ValueError) as exc:
            raise UserError(f"calibrate_shapes={self.calibrate_shapes!r}: {exc}; need [[H, W], ...]") from exc
        if any(h < 8 or w < 8 for h, w in shapes):
            raise UserError(f"calibrate_shapes={shapes}: every shape needs at least 8×8 px")
        object.__setattr__(self, "calibrate_shapes", shapes)
