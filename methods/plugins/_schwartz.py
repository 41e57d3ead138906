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
(:mod:`methods.presets`) are the same features with the global pair-graph
mosaic and the robust locate (``robust=True``): a small yaw/scale refinement
around the first place, a sub-pixel answer with its yaw, and the verdict of
the null rule (:mod:`methods.locate.rules`) at ``false_location_rate``:
whether the best peak stands out from the same search with the query
turned by 180°, and whether other places stand out with it (``ambiguous``).
Configs: :mod:`methods.plugins.schwartz_config`; the calibrated threshold
rule: :mod:`methods.plugins.schwartz_threshold`.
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
from ..locate._robust import Locator, TurnedMatch, overlapping_placements
from ..locate._rules import NullRule, ThresholdRule
from ._feature_method import estimate_from_peak, search_window, tracking_prior
from ._schwartz_config import GrayConfig, LogConfig, OrientationConfig, RatioConfig, SchwartzConfig
from ._schwartz_threshold import ThresholdCalibration


class SchwartzMethod(ThresholdCalibration):
    """Locate a query by the best Schwartz score of its features over the feature map."""

    Config = SchwartzConfig
    #: Features whose phase is ``arg I20``, so that ``yaw_search="phase"`` can read the yaw from a
    #: match (:func:`methods.locate.robust.tensor_yaw`).
    phase_is_orientation = False

    def searcher(self, gmap: GroundMap) -> MapSearcher | TiledSearcher:
        """The map's searcher (spectra, energy sums), built on first use and kept in ``gmap.cache``;
        on a map read in tiles, the windowed searcher of its tiles."""
        if gmap.is_tiled():
            if "tiled_searcher" not in gmap.cache:
                gmap.cache["tiled_searcher"] = TiledSearcher(gmap.features)
            return gmap.cache["tiled_searcher"]
        key = ("searcher", self.config.coarse_levels)
        if key not in gmap.cache:
            gmap.cache[key] = MapSearcher(gmap.features, levels=self.config.coarse_levels)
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
        """A map read in tiles once saved (:data:`methods.map.LAZY_BYTES`) keeps its place index's keypoints."""
        from ._place_index import map_keypoints

        if self.config.global_search == "index" or (self.config.global_search == "auto"
                                                     and result.features.nbytes > LAZY_BYTES):
            return map_keypoints(result.gray)
        return {}

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None,
               candidates: int = 1) -> Estimate:
        query = self.query_and_window(gmap, image, near, radius_px)
        if query is None:
            return Estimate.not_located(reason="the search window holds no placement of the query")
        gray, window = query
        tracking = tracking_prior(near, radius_px) is not None
        if not tracking and self.uses_index(gmap):
            return self._locate_by_index(gmap, gray).answer_as_candidates(candidates)
        estimate = self._locate_in(gmap, gray, window, tracked=tracking)
        if candidates <= len(estimate.candidates) or candidates <= 1 or estimate.score <= 0.0:
            return estimate
        return replace(estimate, candidates=self._candidates(gmap, gray, window, estimate, candidates))

    def _locate_in(self, gmap: GroundMap, gray: np.ndarray, window, *, tracked: bool = False,
                   share: int = 1) -> Estimate:
        """The method's search in ``window`` (a tracking window when ``tracked``), decided by the
        method's located rule at ``1/share`` of its rate per search."""
        if self.config.robust:
            rule = self.rule(gmap, gray.shape, share=share)
            return estimate_from_match(self.match(gmap, gray, window=window, rule=rule), rule)
        peak = self.searcher(gmap).locate(self.features(gray), window=window,
                                          coarse=self.config.coarse_levels > 0,
                                          candidates=self.config.candidates)
        return estimate_from_peak(peak, gray.shape, window=window if tracked else None, map_shape=gmap.shape)

    def rule(self, gmap: GroundMap, shape: tuple[int, int], *, share: int = 1) -> NullRule | ThresholdRule:
        """The robust located rule (``located_rule``): the null rule tests each search of a locate
        (unturned, each fallback turn, the any-heading one) at its share of ``false_location_rate``."""
        if self.config.located_rule == "threshold":
            return ThresholdRule(self.located_threshold(gmap, shape))
        searches = 1 + len(self.config.fallback_degrees) + int(self.config.any_heading)
        return NullRule(self.config.false_location_rate / (searches * share))

    def _candidates(self, gmap: GroundMap, gray: np.ndarray, window, answer: Estimate, count: int
                    ) -> tuple[Candidate, ...]:
        """The answer's candidates (an ambiguous answer's copies first), then the best places away
        from them: each further one found by a search (unturned) that bans every placement
        overlapping those found so far, as a null sample bans its true place.

        A runner-up is marked as standing out only when the located rule
        said so (an ambiguous answer's copies), or, with the threshold rule,
        when its score passes the threshold (it is at most what the whole
        robust procedure would give there).
        """
        by_threshold = self.config.robust and self.config.located_rule == "threshold"
        threshold = self.located_threshold(gmap, gray.shape) if by_threshold else math.inf
        found = list(answer.answer_as_candidates(2).candidates)
        template = self.features(gray)
        searcher = self.searcher(gmap)
        while len(found) < count:
            peak = searcher.locate(template, window=window, coarse=self.config.coarse_levels > 0,
                                   candidates=self.config.candidates,
                                   exclude=[overlapping_placements((c.x_px, c.y_px), gray.shape) for c in found])
            other = estimate_from_peak(peak, gray.shape)
            if other.score <= 0.0:
                break
            stands_out = other.score > threshold if self.config.robust else other.located
            found.append(Candidate(other.x_px, other.y_px, 0.0, other.score, stands_out))
        return tuple(found)

    def _locate_by_index(self, gmap: GroundMap, gray: np.ndarray) -> Estimate:
        """The first located answer in the windows the place index proposes, most votes first, each
        window one search of the rule's share; else the most settled, best-scoring answer."""
        (big_h, big_w), (h, w) = gmap.shape, gray.shape
        windows = []
        for x0, y0, x1, y1 in self.place_index(gmap).windows(gray):
            window = (max(0, math.floor(x0)), max(0, math.floor(y0)),
                      min(big_w - w, math.ceil(x1)), min(big_h - h, math.ceil(y1)))
            if window[0] <= window[2] and window[1] <= window[3]:
                windows.append(window)
        best = Estimate.not_located(reason="the map's place index proposes no place for the query")
        for window in windows:
            found = self._locate_in(gmap, gray, window, share=len(windows))
            if found.located:
                return found
            best = max(best, found, key=lambda e: (e.verdict == "ambiguous", e.score))
        return best

    def match(self, gmap: GroundMap, gray: np.ndarray, *, window=None, rule: NullRule | ThresholdRule | None = None,
              away_from: tuple[float, float] | None = None) -> TurnedMatch | None:
        """The robust procedure (:class:`methods.locate.robust.Locator`) with this config's grids, then
        (``any_heading``, whole map) a global search at the heading keypoints propose."""
        c = self.config
        if c.yaw_search == "phase" and not self.phase_is_orientation:
            raise UserError(f"{self.name}: yaw_search='phase' needs orientation-tensor features "
                            "(i20_ratio); use yaw_search='grid'")
        locator = Locator(self.searcher(gmap), self.features, gray, window=window,
                          coarse=c.coarse_levels > 0, candidates=c.candidates,
                          yaws=[math.radians(v) for v in c.turn_degrees], scales=c.scales,
                          radius_px=c.refine_radius_px,
                          fallback_yaws=[math.radians(v) for v in c.fallback_degrees], rule=rule,
                          away_from=away_from, analytic_yaw=c.yaw_search == "phase")
        locator.locate()
        whole_map = window is None or tuple(window) == search_window(gmap.shape, gray.shape, None, None)
        if c.any_heading and whole_map and not gmap.is_tiled() and not locator.passed():
            turned = locate_any_heading(self.features, gmap.features, gmap, gray,
                                        phase_yaw=self.phase_is_orientation, away_from=away_from)
            if turned is not None:
                locator.turned_searches([turned.yaw])
        return locator.answer()


def estimate_from_match(found: TurnedMatch | None, rule: NullRule | ThresholdRule) -> Estimate:
    """The Estimate of the robust procedure's answer, with its search's verdict (an ambiguous one
    lists the places that stand out as its candidates)."""
    if found is None:
        return Estimate.not_located(reason="no placement of the query scores above 0")
    confidence = min(max(1.0 - found.second / found.score, 0.0), 1.0)
    decision = found.decision or rule.decide(Evidence(found.score, (found.x_px, found.y_px)))
    estimate = Estimate(found.x_px, found.y_px, found.yaw, found.score, confidence, verdict=decision.verdict,
                        reason=decision.reason, chance=decision.chance)
    if decision.verdict != "ambiguous":
        return estimate
    return replace(estimate, candidates=decision.candidates(Candidate(found.x_px, found.y_px, found.yaw,
                                                                      found.score, True)))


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
