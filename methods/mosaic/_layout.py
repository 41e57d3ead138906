"""What the survey's shape decides in a pair-graph mosaic: a ``Layout`` (a grid here, a free path in
:mod:`._free_path`) supplies the frames, the pairs and their null, the priors and the canvas.

The pipeline (:mod:`._pipeline`) is the same for every layout: register the
null and the pairs, accept, solve every placement at once, compose, report.
"""

from __future__ import annotations

import abc
from typing import Callable, ClassVar

import numpy as np

from ...datasets._plan import SurveyPlan
from ...datasets._session import Session
from ...errors import UserError
from ..core._features import to_gray
from ._compose import shift_to_canvas
from ._frame_stream import Prepared
from ._options import MosaicRun
from ._pose_graph import SolveResult
from ._sequential import survey_layout
from ._survey_pairs import Pair, nominal_centres, null_pairs, overlapping_pairs

FeatureFn = Callable[[np.ndarray], np.ndarray]


class Layout(abc.ABC):
    """The frames of a survey, how they pair and where they go on the canvas.

    Attributes
    ----------
    survey : Session
    features : callable
        ``features(gray) -> ndarray``: the method's feature image of a frame.
    options : MosaicRun
    used : list of int
        Survey indices that go into the map.
    frame_size : (int, int)
        ``(H, W)`` of every frame.
    centres : ndarray, shape (N, 2)
        Every frame's recorded (or planned) centre in map pixels.
    compose_size : (int, int)
        Size of the arrays :meth:`layers` returns.
    """

    #: How the error of a too small survey begins (``{reason}`` is the calibration's).
    too_small: ClassVar[str] = "{reason}"
    #: Whether the report adds the error against the true poses after the best rigid motion.
    rigid: ClassVar[bool] = False

    def __init__(self, survey: Session, features: FeatureFn, options: MosaicRun, used: list[int],
                 frame_size: tuple[int, int], centres: np.ndarray, compose_size: tuple[int, int]):
        self.survey, self.features, self.options = survey, features, options
        self.used, self.frame_size, self.centres, self.compose_size = used, frame_size, centres, compose_size

    @abc.abstractmethod
    def prepare(self, frame: int) -> Prepared:
        """What registering a frame's pairs needs: its features and the mask of its usable pixels."""

    @abc.abstractmethod
    def pairs(self) -> list[Pair]:
        """The pairs to register, each with its nominal offset and search."""

    @abc.abstractmethod
    def nulls(self, pairs: list[Pair]) -> list[Pair]:
        """Frames that cannot overlap, each at a real pair's nominal offset and search."""

    @abc.abstractmethod
    def prior(self) -> np.ndarray:
        """``(x_px, y_px, yaw)`` per used frame that the solve is weakly pulled towards."""

    @abc.abstractmethod
    def layers(self, frame: int) -> tuple[list, np.ndarray | None]:
        """A frame's feature and gray layers for composing, and its weight (None: the rectangle's)."""

    @abc.abstractmethod
    def describe(self, pairs: list[Pair]) -> dict:
        """What the report says of the layout, its searches and its ``pairs``."""

    def heading(self, solved_yaw: np.ndarray) -> np.ndarray:
        """Each used frame's yaw in the map from the solved one (the solved yaw itself by default)."""
        return solved_yaw

    def place(self, solved: SolveResult) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
        """The map's placements (NaN rows for unused frames), those of the :meth:`layers`, and the canvas shape."""
        placements = np.full((len(self.survey), 3), np.nan)
        placements[self.used] = solved.placements
        placements[self.used, 2] = self.heading(solved.placements[:, 2])
        placements, shape = shift_to_canvas(placements, self.frame_size)
        on_canvas = placements.copy()
        on_canvas[self.used, 2] = solved.placements[:, 2]
        return placements, on_canvas, shape


def interior_mask(frame_size: tuple[int, int], border_px: int) -> np.ndarray:
    """Frame pixels at least ``border_px`` from the border.

    Filtered features (orientation tensor, LoG) are distorted near the frame
    border, where the filters reach past it; seams lie exactly there, and
    matching the distorted band biased pair offsets by 0.2 px per seam
    (1 px and more on narrow seams) in our tests. Masking a few pixels
    removes the bias.
    """
    h, w = frame_size
    if not 0 <= 2 * border_px < min(h, w):
        raise UserError(f"border_px={border_px}: need 0 <= border < half the frame size {frame_size}")
    mask = np.zeros(frame_size, bool)
    mask[border_px:h - border_px, border_px:w - border_px] = True
    return mask


class GridLayout(Layout):
    """A grid of columns and stops: pairs along columns, across them and diagonally; the plan's null.

    The nominal centres are the recorded poses when every frame has one, else the plan's.
    """

    too_small = "global mosaic: survey too small to calibrate the pair threshold ({reason}); " \
                "use mosaic='sequential' for it"

    def __init__(self, survey: Session, features: FeatureFn, plan: SurveyPlan | None, options: MosaicRun):
        self.plan, self.columns, used, frame_size = survey_layout(survey, plan, options.every_other)
        centres, self.nominal_source = nominal_centres(survey, self.plan)
        super().__init__(survey, features, options, used, frame_size, centres, frame_size)
        self.mask = interior_mask(frame_size, options.border_px)

    def prepare(self, frame: int) -> Prepared:
        return Prepared(self.features(to_gray(self.survey.frames[frame].image)), self.mask)

    def pairs(self) -> list[Pair]:
        o = self.options
        return overlapping_pairs(self.centres, self.columns, self.plan, self.frame_size,
                                 min_pair_overlap=o.min_pair_overlap, stop_search_px=o.stop_search_px,
                                 column_search_px=o.column_search_px)

    def nulls(self, pairs: list[Pair]) -> list[Pair]:
        return null_pairs(self.centres, self.used, pairs, self.plan, self.frame_size, self.options.null_samples,
                          seed=self.options.seed)

    def prior(self) -> np.ndarray:
        recorded = self.nominal_source == "recorded"
        yaw = np.nan_to_num(self.survey.poses_array()[self.used, 2]) if recorded else 0.0
        return np.column_stack([self.centres[self.used], np.broadcast_to(yaw, len(self.used))])

    def layers(self, frame: int) -> tuple[list, None]:
        gray = to_gray(self.survey.frames[frame].image)
        return [self.features(gray), gray], None

    def describe(self, pairs: list[Pair]) -> dict:
        o = self.options
        return {"every_other": o.every_other, "nominal_source": self.nominal_source,
                "stop_search_px": o.stop_search_px, "column_search_px": o.column_search_px}
