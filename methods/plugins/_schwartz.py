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

Beyond the thesis (``docs/beyond-the-thesis.md``), the presets
``i20_ratio_global``, ``log_global`` and ``gray17_global``
(:mod:`methods._presets`) are the same features with the global pair-graph
mosaic and the robust locate (``robust=True``): a small yaw/scale refinement
around the first place, a sub-pixel answer with its yaw, and the verdict of
the null rule (:mod:`methods.locate._rules`) at ``false_location_rate``:
whether the best peak stands out from the same search with the query
turned by 180°, and whether other places stand out with it (``ambiguous``).
Configs: :mod:`methods.plugins._schwartz_config`; the calibrated threshold
rule: :mod:`methods.plugins._schwartz_threshold`. A locate is a composition
(:meth:`SchwartzMethod.pipeline`, :mod:`methods.locate._pipeline`): the map's
searcher, the config's rule, the robust stages as its refinement, and on a
large map the place index's windows as its proposal.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ...errors import UserError
from .._estimate import Candidate, Estimate
from .._map import LAZY_BYTES, GroundMap
from .._registry import register
from ..core._evidence import Evidence
from ..core._features import i20_angle, i20_ratio, log_enhance, normalize_gray
from ..core._search import MapSearcher
from ..core._tiled_search import TiledSearcher
from ..locate._any_heading import locate_any_heading
from ..locate._pipeline import LocatePipeline, Query, peak_match
from ..locate._robust import RobustRefine, TurnedMatch, overlapping_placements
from ..locate._rules import PEAK, BestPeakRule, NullRule, Rule, ThresholdRule
from ._feature_method import search_window, tracking_prior
from ._schwartz_config import GrayConfig, LogConfig, OrientationConfig, RatioConfig, SchwartzConfig
from ._schwartz_threshold import ThresholdCalibration


class SchwartzMethod(ThresholdCalibration):
    """Locate a query by the best Schwartz score of its features over the feature map."""

    Config = SchwartzConfig
    #: Features whose phase is ``arg I20``, so that ``yaw_search="phase"`` can read the yaw from a
    #: match (:func:`methods.locate._robust.tensor_yaw`).
    phase_is_orientation = False

    def searcher(self, gmap: GroundMap) -> MapSearcher | TiledSearcher:
        """The map's searcher (spectra, energy sums), built on first use and kept in ``gmap.cache``;
        on a map read in tiles, the windowed searcher of its tiles."""
        if gmap.is_tiled():
            if "tiled_searcher" not in gmap.cache:
                gmap.cache["tiled_searcher"] = TiledSearcher(gmap.features)
            return gmap.cache["tiled_searcher"]
        key = ("searcher", self.config.search.coarse_levels)
        if key not in gmap.cache:
            gmap.cache[key] = MapSearcher(gmap.features, levels=self.config.search.coarse_levels)
        return gmap.cache[key]

    def uses_index(self, gmap: GroundMap) -> bool:
        """Whether a global locate goes through the map's place index (``global_search``)."""
        mode = self.config.global_search
        return mode == "index" or (mode == "auto" and gmap.is_tiled())

    def place_index(self, gmap: GroundMap):
        """The map's place index: from the keypoints saved with it, else detected now (kept in ``gmap.cache``)."""
        # imported here: the index is ORB's vote, and importing the ORB plugin registers it, which
        # must come after this module's methods (the registry lists built-ins in their order)
        from ._place_index import EXTRAS as PLACE_EXTRAS
        from ._place_index import PlaceIndex, map_keypoints

        if "place_index" not in gmap.cache:
            extras = gmap.extras if all(k in gmap.extras for k in PLACE_EXTRAS) else map_keypoints(gmap.gray)
            gmap.cache["place_index"] = PlaceIndex(extras)
        return gmap.cache["place_index"]

    def map_extras(self, result, frame_size: tuple[int, int]) -> dict:
        """A map read in tiles once saved (:data:`methods._map.LAZY_BYTES`) keeps its place index's keypoints."""
        from ._place_index import map_keypoints

        if self.config.global_search == "index" or (self.config.global_search == "auto"
                                                     and result.features.nbytes > LAZY_BYTES):
            return map_keypoints(result.gray)
        return {}

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None,
               candidates: int = 1) -> Estimate:
        found = self.query_and_window(gmap, image, near, radius_px)
        if found is None:
            return Estimate.not_located(reason="the search window holds no placement of the query")
        tracked = tracking_prior(near, radius_px) is not None
        query = Query(found[0], found[1], gmap.shape, self.features, tracked=tracked)
        indexed = not tracked and self.uses_index(gmap)
        estimate = self.pipeline(gmap, query.gray.shape, indexed=indexed).locate(query)
        if indexed:
            return estimate.answer_as_candidates(candidates)
        if candidates <= len(estimate.candidates) or candidates <= 1 or estimate.score <= 0.0:
            return estimate
        return replace(estimate, candidates=self._candidates(gmap, query, estimate, candidates))

    def pipeline(self, gmap: GroundMap, shape: tuple[int, int], *, indexed: bool = False) -> LocatePipeline:
        """This config's locate: the map's searcher and the located rule; ``robust``: refined by the
        robust stages; ``indexed``: in the windows the map's place index proposes."""
        from ._place_index import IndexProposal

        c = self.config
        return LocatePipeline(self.searcher(gmap), self.rule(gmap, shape), self.refiner(gmap) if c.robust else None,
                              IndexProposal(self.place_index(gmap)) if indexed else None,
                              coarse=c.search.coarse_levels > 0, candidates=c.search.candidates)

    def rule(self, gmap: GroundMap, shape: tuple[int, int]) -> Rule:
        """The located rule: the thesis's best peak, or (``robust``) ``located_rule``: the null rule tests
        each search of a locate (unturned, each fallback turn, the any-heading one) at its share of
        ``false_location_rate``."""
        c = self.config
        if not c.robust:
            return BestPeakRule()
        if c.calibration.located_rule == "threshold":
            return ThresholdRule(self.located_threshold(gmap, shape))
        return NullRule(c.rule.false_location_rate, searches=1 + len(c.refine.fallback_degrees) + int(c.refine.any_heading))

    def refiner(self, gmap: GroundMap) -> RobustRefine:
        """The robust stages with this config's grids (and, ``any_heading``, the any-heading proposal)."""
        c = self.config
        if c.refine.yaw_search == "phase" and not self.phase_is_orientation:
            raise UserError(f"{self.name}: yaw_search='phase' needs orientation-tensor features "
                            "(i20_ratio); use yaw_search='grid'")
        return RobustRefine(self.features, tuple(math.radians(v) for v in c.refine.turn_degrees), c.refine.scales,
                            c.refine.refine_radius_px, tuple(math.radians(v) for v in c.refine.fallback_degrees),
                            analytic_yaw=c.refine.yaw_search == "phase",
                            heading=self._heading(gmap) if self.any_heading_search(gmap) else None)

    def phase_window_search(self, gmap: GroundMap) -> bool:
        """Yes for features whose phase is the orientation, in a map held whole."""
        return self.phase_is_orientation and not gmap.is_tiled()

    def any_heading_search(self, gmap: GroundMap) -> bool:
        """Yes with ``any_heading``, in a map held whole."""
        return self.config.refine.any_heading and not gmap.is_tiled()

    def _heading(self, gmap: GroundMap):
        """``heading(gray, window, away_from)``: the yaw keypoints propose for a whole-map search, else None."""
        def heading(gray, window, away_from):
            if window is not None and tuple(window) != search_window(gmap.shape, gray.shape, None, None):
                return None
            turned = locate_any_heading(self.features, gmap.features, gmap, gray,
                                        phase_yaw=self.phase_is_orientation, away_from=away_from)
            return None if turned is None else turned.yaw
        return heading

    def match(self, gmap: GroundMap, gray: np.ndarray, *, away_from: tuple[float, float] | None = None
              ) -> TurnedMatch | None:
        """The robust stages on the whole map without a rule, ignoring the placements around
        ``away_from``: a null sample of the calibrated threshold."""
        return self.refiner(gmap).turned(self.searcher(gmap), gray, None, None, coarse=self.config.search.coarse_levels > 0,
                                         candidates=self.config.search.candidates, away_from=away_from)

    def _candidates(self, gmap: GroundMap, query: Query, answer: Estimate, count: int) -> tuple[Candidate, ...]:
        """The answer's candidates (an ambiguous answer's copies first), then the best places away
        from them: each further one found by a search (unturned) that bans every placement
        overlapping those found so far, as a null sample bans its true place.

        A runner-up is marked as standing out only when the located rule
        said so (an ambiguous answer's copies), or, for a rule that decides on
        a peak alone (the threshold, the best peak), when it decides so on the
        runner-up's score (with the threshold, at most what the whole robust
        procedure would give there).
        """
        rule, shape = self.rule(gmap, query.gray.shape), query.gray.shape
        found = list(answer.answer_as_candidates(2).candidates)
        searcher = self.searcher(gmap)
        while len(found) < count:
            peak = searcher.locate(query.template, window=query.window, coarse=self.config.search.coarse_levels > 0,
                                   candidates=self.config.search.candidates,
                                   exclude=[overlapping_placements((c.x_px, c.y_px), shape) for c in found])
            other = LocatePipeline.decide(peak_match(peak, shape), BestPeakRule())
            if other.score <= 0.0:
                break
            stands_out = (rule.needs == PEAK and other.located
                          and rule.decide(Evidence(other.score, (other.x_px, other.y_px))).located)
            found.append(Candidate(other.x_px, other.y_px, 0.0, other.score, stands_out))
        return tuple(found)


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
    phase_is_orientation = True

    def features(self, gray):
        return i20_ratio(gray, sigma1=self.config.sigma1, sigma2=self.config.sigma2, eps=self.config.eps)
