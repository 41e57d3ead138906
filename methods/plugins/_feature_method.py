"""What every method whose map is a mosaic of the survey shares.

The thesis's map types differ only in the feature image of a frame (thesis
Section 4.3): the map is that feature of every survey frame, mosaiced, and a
query gets the same preprocessing before it is matched (Section 5.1). So a
method here declares ``features(gray)`` and how it matches; building the map,
the query's preprocessing, the tracking window and the answer's shape are
common.
"""

from __future__ import annotations

import abc
import math
import time
from dataclasses import dataclass
from typing import ClassVar

import cv2
import numpy as np

from ...datasets._plan import SurveyPlan, grid_plan
from ...datasets._session import Session, check_survey
from ...errors import UserError
from .._base import Method
from .._config import options
from .._map import GroundMap
from .._options import MOSAIC_STRATEGIES, MosaicOptions
from .._tiles import Tiling
from ..core._features import to_gray
from ..mosaic._compose import MosaicResult
from ..mosaic._options import MosaicRun
from ..mosaic._pipeline import mosaic_global
from ..mosaic._sequential import free_path_refusal, mosaic_sequential

#: The mosaicing strategies a config may name (:data:`methods._options.MOSAIC_STRATEGIES`), each
#: ``fn(survey, features, *, plan, options) -> MosaicResult``.
MOSAICS = dict(zip(MOSAIC_STRATEGIES, (mosaic_sequential, mosaic_global)))


@dataclass(frozen=True)
class MosaicConfig:
    """Options of a mosaic-based method: how its survey is mosaiced (a method's config adds its own).

    Attributes
    ----------
    mosaicing : MosaicOptions
        The mosaic's options (:class:`methods._options.MosaicOptions`).
    """

    mosaicing: MosaicOptions = options(MosaicOptions)


def tracking_prior(near, radius_px) -> tuple[float, float, float] | None:
    """``(x_px, y_px, radius_px)`` of a tracking prior, or None to search the whole map.

    ``near`` and ``radius_px`` go together, as on the command line: one
    without the other would silently search the whole map. A radius of 0
    leaves one placement, whose score nothing rivals (confidence 1), so the
    radius must be > 0.

    Raises
    ------
    UserError
        One of the two without the other, or values that are not finite, or a radius <= 0.
    """
    if near is None and radius_px is None:
        return None
    if near is None or radius_px is None:
        raise UserError(f"near={near!r}, radius_px={radius_px!r}: give both (a map position and the radius "
                        "of the window around it) or neither (the whole map)")
    try:
        x_px, y_px = near
        cx, cy, radius = float(x_px), float(y_px), float(radius_px)
    except (TypeError, ValueError) as exc:
        raise UserError(f"near={near!r}, radius_px={radius_px!r}: need (x_px, y_px) and a radius") from exc
    if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(radius) and radius > 0):
        raise UserError(f"near={near}, radius_px={radius_px}: need a finite map position and a radius > 0")
    return cx, cy, radius


def search_window(map_shape: tuple[int, int], query_shape: tuple[int, int],
                  near: tuple[float, float] | None, radius_px: float | None):
    """Top-left placements to search: ``(x0, y0, x1, y1)`` inclusive, or None when none fit.

    Without a tracking prior every placement of the query inside the map;
    with one, placements whose centre lies within ``radius_px`` (per axis)
    of ``near``.
    """
    (big_h, big_w), (h, w) = map_shape, query_shape
    x_max, y_max = big_w - w, big_h - h
    if x_max < 0 or y_max < 0:
        return None
    prior = tracking_prior(near, radius_px)
    if prior is None:
        return 0, 0, x_max, y_max
    cx, cy, radius = prior
    left, top = cx - (w - 1) / 2.0, cy - (h - 1) / 2.0
    x0, x1 = max(0, math.floor(left - radius)), min(x_max, math.ceil(left + radius))
    y0, y1 = max(0, math.floor(top - radius)), min(y_max, math.ceil(top + radius))
    if x0 > x1 or y0 > y1:
        return None
    return x0, y0, x1, y1


class MosaicMethod(Method):
    """A method whose map is the survey mosaiced in the method's own features.

    Subclasses set ``every_other`` (9 instead of 17 boundaries per column) and
    ``pair_score`` (how the mosaic scores pair offsets), and implement
    :meth:`features` and :meth:`locate`.
    """

    Config: ClassVar[type] = MosaicConfig
    every_other: ClassVar[bool] = False
    pair_score: ClassVar[str] = "schwartz"

    def __init__(self, config=None, **overrides):
        super().__init__(config, **overrides)
        # Surface a bad feature parameter (e.g. an even LoG size) now, not after a long build.
        self.features(np.zeros((32, 32), np.float32))

    @abc.abstractmethod
    def features(self, gray: np.ndarray) -> np.ndarray:
        """The feature image of one float32 gray frame (map frames and queries alike)."""

    def mosaic(self, survey: Session, plan: SurveyPlan, *, tiling: Tiling = Tiling(),
               scheduler: str | None = None) -> MosaicResult:
        """Mosaic the survey with the configured strategy in this method's features (``tiling`` and
        ``scheduler`` as for :meth:`build_map`)."""
        c = self.config.mosaicing
        run = MosaicRun(score=self.pair_score, every_other=self.every_other, stop_search_px=c.stop_search_px,
                        column_search_px=c.column_search_px, min_overlap=c.min_overlap, tiling=tiling,
                        scheduler=scheduler)
        return MOSAICS[c.mosaic](survey, self.features, plan=plan, options=run)

    def map_extras(self, result: MosaicResult, frame_size: tuple[int, int]) -> dict:
        """Method-specific arrays saved with the map (none by default)."""
        return {}

    def build_map(self, survey: Session, *, tiling: Tiling = Tiling(), scheduler: str | None = None) -> GroundMap:
        """Mosaic the survey (pairs on ``scheduler``'s cluster, if given, canvas in ``tiling``'s tiles);
        the map records placements, poses, plan and the mosaic report."""
        if len(survey) == 0:
            raise UserError("survey has no frames; record or choose a survey with pictures")
        check_survey(survey)
        start = time.perf_counter()
        plan = grid_plan(survey)
        if plan is None and self.config.mosaicing.mosaic != "global":
            raise UserError(f"{self.name}: {free_path_refusal()}")
        result = self.mosaic(survey, plan, tiling=tiling, scheduler=scheduler)
        frame_size = next(tuple(int(v) for v in survey.frames[i].image.shape[:2]) for i in range(len(survey))
                          if not np.isnan(result.placements[i, 0]))
        extras = self.map_extras(result, frame_size)
        meta = {"build_s": round(time.perf_counter() - start, 3), "plan": plan.to_dict() if plan else None,
                "frames": len(survey), "mosaic": result.report}
        return GroundMap(features=result.features, gray=result.gray, placements=result.placements,
                         frame_poses=survey.poses_array(), frame_size=frame_size,
                         mm_per_px=float(survey.mm_per_px), method=self.name, config=self.config_dict(),
                         extras=extras, meta=meta, tile_px=tiling.tile_px)

    def query_gray(self, image: np.ndarray) -> np.ndarray | None:
        """The query's gray values, or None when it has no texture to match (constant)."""
        gray = to_gray(image)
        low, high, _, _ = cv2.minMaxLoc(gray)
        return None if high <= low else gray

    def query_and_window(self, gmap: GroundMap, image: np.ndarray, near, radius_px
                         ) -> tuple[np.ndarray, tuple[int, int, int, int]] | None:
        """The query's gray values and the placements to search, or None when nothing can match.

        Checks that ``gmap`` is this method's; None for a constant query or a
        window that leaves no placement (callers answer ``Estimate.not_located()``).
        """
        self.check_map(gmap)
        tracking_prior(near, radius_px)   # a bad prior is an error even for a query that cannot match
        gray = self.query_gray(image)
        if gray is None:
            return None
        window = search_window(gmap.shape, gray.shape, near, radius_px)
        return None if window is None else (gray, window)
