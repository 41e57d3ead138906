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
around the first place, a sub-pixel answer with its yaw, and ``located``
decided at ``false_location_rate``: for ``i20_ratio_global`` by how far the
best peak stands out from its distinct rivals, for the other two by a
threshold set from a null distribution of survey-frame crops.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from groundmap.datasets.errors import UserError
from groundmap.datasets.session import Session
from groundmap.methods.config import flag, locate_field, locate_identity, whole_number
from groundmap.methods.core.features import i20_angle, i20_ratio, log_enhance, normalize_gray, to_gray
from groundmap.methods.core.search import MapSearcher
from groundmap.methods.core.tiled_search import TiledSearcher
from groundmap.methods.core.threads import core_budget, one_opencv_thread, process_pool, set_fft_threads
from groundmap.methods.estimate import Candidate, Estimate
from groundmap.methods.locate.calibration import (Calibration, calibrate as calibrate_scores, min_null_samples,
                                                  null_crop_scores)
from groundmap.methods.locate.any_heading import locate_any_heading
from groundmap.methods.locate.distinct import RIVALS
from groundmap.methods.locate.robust import Locator, TurnedMatch, overlapping_placements
from groundmap.methods.map import LAZY_BYTES, GroundMap
from groundmap.methods.registry import register

from .feature_method import MosaicConfig, MosaicMethod, estimate_from_peak, search_window, tracking_prior
from .feature_method import MosaicConfig, MosaicMethod, estimate_from_peak, tracking_prior

#: The thesis's crops (Tables 5.1–5.3) and Table 5.4's parts: thresholds precomputed at build.
CALIBRATE_SHAPES = ((200, 300), (120, 160), (60, 120), (80, 160))


def shape_label(shape) -> str:
    """``"HxW"``: the key of a located threshold in the map's metadata."""
    return f"{int(shape[0])}x{int(shape[1])}"


#: Values of ``SchwartzConfig.global_search``.
GLOBAL_SEARCHES = ("auto", "whole", "index")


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
    located_rule : {"threshold", "distinct"}
        Robust only: how ``located`` is decided. ``"threshold"``: the score
        passes a threshold set at build from a null distribution of
        survey-frame crops located away from their true place (the fields
        ``null_*`` and ``calibrate_shapes``). ``"distinct"``: the global
        search's best peak stands out from its distinct rivals in the same
        search (:mod:`methods.locate.distinct`): nothing to calibrate, any
        query size, a tracking window's answer is left to the tracker's own
        tests (docs/beyond-the-thesis.md, section 7).
    false_location_rate : float
        Robust only: accepted fraction of false locations; the located
        threshold is set at it (``"threshold"``), or it is shared among the
        global searches of a locate, each tested at its share (``"distinct"``).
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
    located_rule: str = "threshold"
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
        if self.located_rule not in ("threshold", "distinct"):
            raise UserError(f"located_rule={self.located_rule!r}: choose threshold or distinct")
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


class SchwartzMethod(MosaicMethod):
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
        from .place_index import EXTRAS as PLACE_EXTRAS, PlaceIndex, map_keypoints

        if "place_index" not in gmap.cache:
            extras = gmap.extras if all(k in gmap.extras for k in PLACE_EXTRAS) else map_keypoints(gmap.gray)
            gmap.cache["place_index"] = PlaceIndex(extras)
        return gmap.cache["place_index"]

    def map_extras(self, result, frame_size: tuple[int, int]) -> dict:
        """A map read in tiles once saved (:data:`methods.map.LAZY_BYTES`) keeps its place index's keypoints."""
        from .place_index import map_keypoints

        if self.config.global_search == "index" or (self.config.global_search == "auto"
                                                     and result.features.nbytes > LAZY_BYTES):
            return map_keypoints(result.gray)
        return {}

    def build_map(self, survey: Session) -> GroundMap:
        """The mosaic map; a robust method deciding by threshold also keeps null frames and the thresholds."""
        gmap = super().build_map(survey)
        if self.config.robust and self.config.located_rule == "threshold":
            start = time.perf_counter()
            kept = [k for k in range(0, len(survey), self.config.null_frame_step)
                    if not np.isnan(gmap.placements[k, 0])]
            gmap.extras["null_frames"] = np.stack([
                np.clip(np.rint(to_gray(survey.frames[k].image)), 0, 255).astype(np.uint8) for k in kept])
            gmap.extras["null_frame_index"] = np.asarray(kept, np.int64)
            # whole frames too (what `groundmap track` locates, which would otherwise stall its first
            # frame), when enough frames are kept for distinct whole-frame null samples
            frame = tuple(gmap.frame_size)
            shapes = dict.fromkeys((*self.config.calibrate_shapes, frame))
            fits = [s for s in shapes if s[0] <= frame[0] and s[1] <= frame[1]
                    and (s != frame or len(kept) >= min_null_samples(self.config.false_location_rate, tail=True))]
            stamp = {"confidence": self.config.null_confidence, "locate": locate_identity(self.config)}
            gmap.meta["located_thresholds"] = {shape_label(s): {**c.to_dict(), **stamp}
                                               for s, c in zip(fits, self.calibrate_all(gmap, fits))}
            gmap.meta["calibrate_s"] = round(time.perf_counter() - start, 3)
        return gmap

    def calibrate_all(self, gmap: GroundMap, shapes) -> list[Calibration]:
        """:meth:`calibrate` of each shape. When this process may use several cores (not inside a
        bench worker, which has its share of them), the null samples are scored in parts of
        :data:`NULL_PART` over worker processes, the largest shapes' first, so the cores finish together."""
        shapes = [tuple(s) for s in shapes]
        workers = core_budget()
        if workers <= 1:
            with one_opencv_thread():
                return [self.calibrate(gmap, s) for s in shapes]
        counts = {s: self.null_count(gmap, s) for s in sorted(set(shapes), key=lambda s: -s[0] * s[1])}
        parts = [(s, slice(start, min(start + NULL_PART, n))) for s, n in counts.items()
                 for start in range(0, n, NULL_PART)]
        scores: dict[tuple[int, int], list[float]] = {s: [] for s in shapes}
        with process_pool(min(workers, len(parts)), initializer=_calibration_worker, initargs=(self, gmap)) as pool:
            for (shape, _), part_scores in zip(parts, pool.map(_null_scores_in_worker, parts)):
                scores[shape] += part_scores
        return [self._calibration(scores[s]) for s in shapes]

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None,
               candidates: int = 1) -> Estimate:
        query = self.query_and_window(gmap, image, near, radius_px)
        if query is None:
            return Estimate.not_located()
        gray, window = query
        tracking = tracking_prior(near, radius_px) is not None
        if not tracking and self.uses_index(gmap):
            return self._locate_by_index(gmap, gray)
        estimate = self._locate_in(gmap, gray, window, edge_check=tracking)
        if candidates <= 1 or estimate.score <= 0.0:
            return estimate
        return replace(estimate, candidates=self._candidates(gmap, gray, window, estimate, candidates))

    def _locate_in(self, gmap: GroundMap, gray: np.ndarray, window, *, edge_check: bool = False) -> Estimate:
        """The method's search in ``window``; with ``edge_check`` (a tracking window) a plain search's
        peak on the window's edge is not located."""
        if self.config.robust:
            return self._locate_robust(gmap, gray, window, tracked=edge_check)
        peak = self.searcher(gmap).locate(self.features(gray), window=window,
                                          coarse=self.config.coarse_levels > 0,
                                          candidates=self.config.candidates)
        return estimate_from_peak(peak, gray.shape, window=window if edge_check else None, map_shape=gmap.shape)

    def _candidates(self, gmap: GroundMap, gray: np.ndarray, window, answer: Estimate, count: int
                    ) -> tuple[Candidate, ...]:
        """The answer and the best places away from it: each further one found by a search (unturned)
        that bans every placement overlapping those found so far, as a null sample bans its true place.

        Its score is at most what the whole robust procedure would give there,
        so a runner-up marked located surely passes the located threshold. With
        the distinct-peak rule a runner-up is never marked located: the answer
        alone stood out from its rivals (docs/beyond-the-thesis.md, section 7).
        After a located answer the search stops at the first runner-up that
        is not located (those after it score lower still): on a floor without
        copies a located answer costs one search more. An answer the threshold
        refuses (a floor whose copies raised it) gets all its runners-up.
        """
        by_threshold = self.config.robust and self.config.located_rule == "threshold"
        threshold = self.located_threshold(gmap, gray.shape) if by_threshold else 0.0
        found = [Candidate(answer.x_px, answer.y_px, answer.yaw, answer.score, answer.located)]
        template = self.features(gray)
        searcher = self.searcher(gmap)
        while len(found) < count and (found[-1].located or not answer.located):
            peak = searcher.locate(template, window=window, coarse=self.config.coarse_levels > 0,
                                   candidates=self.config.candidates,
                                   exclude=[overlapping_placements((c.x_px, c.y_px), gray.shape) for c in found])
            other = estimate_from_peak(peak, gray.shape)
            if other.score <= 0.0:
                break
            found.append(Candidate(other.x_px, other.y_px, 0.0, other.score,
                                   (other.score > threshold if by_threshold
                                    else other.located and not self.config.robust)))
        return tuple(found)

    def _locate_by_index(self, gmap: GroundMap, gray: np.ndarray) -> Estimate:
        """The first located answer in the windows the place index proposes, most votes first; else
        the best (not located when the index proposes none)."""
        best = Estimate.not_located()
        (big_h, big_w), (h, w) = gmap.shape, gray.shape
        for x0, y0, x1, y1 in self.place_index(gmap).windows(gray):
            window = (max(0, math.floor(x0)), max(0, math.floor(y0)),
                      min(big_w - w, math.ceil(x1)), min(big_h - h, math.ceil(y1)))
            if window[0] > window[2] or window[1] > window[3]:
                continue
            found = self._locate_in(gmap, gray, window)
            if found.located:
                return found
            best = max(best, found, key=lambda e: e.score)
        return best

    def match(self, gmap: GroundMap, gray: np.ndarray, *, window=None, threshold: float | None = None,
              rate: float | None = None, rivals: int = 0,
              away_from: tuple[float, float] | None = None) -> TurnedMatch | None:
        """The robust procedure (:class:`methods.locate.robust.Locator`) with this config's grids."""
        c = self.config
        if c.yaw_search == "phase" and not self.phase_is_orientation:
            raise UserError(f"{self.name}: yaw_search='phase' needs orientation-tensor features "
                            "(i20_ratio); use yaw_search='grid'")
        found = Locator(self.searcher(gmap), self.features, gray, window=window,
                        coarse=c.coarse_levels > 0, candidates=c.candidates,
                        yaws=[math.radians(v) for v in c.turn_degrees], scales=c.scales,
                        radius_px=c.refine_radius_px,
                        fallback_yaws=[math.radians(v) for v in c.fallback_degrees], threshold=threshold,
                        rate=rate, rivals=rivals, away_from=away_from,
                        analytic_yaw=c.yaw_search == "phase").locate()
        whole_map = window is None or tuple(window) == search_window(gmap.shape, gray.shape, None, None)
        if c.any_heading and whole_map and (found is None or (found.chance >= rate if rate is not None
                                                                   else threshold is None or found.score <= threshold)):
            turned = locate_any_heading(self.features, gmap.features, gmap, gray, threshold=threshold,
                                        phase_yaw=self.phase_is_orientation, away_from=away_from)
            if turned is not None and (found is None or turned.score > found.score):
                return turned
        return found

    def calibrate(self, gmap: GroundMap, shape: tuple[int, int]) -> Calibration:
        """Located threshold for queries of ``shape``, from :meth:`null_scores`."""
        return self._calibration(self.null_scores(gmap, shape))

    def null_count(self, gmap: GroundMap, shape: tuple[int, int]) -> int:
        """How many null samples calibrate ``shape``: ``null_queries``, but whole frames (one crop
        each) at most one per kept survey frame."""
        if "null_frames" not in gmap.extras:
            raise UserError(f"map built by {gmap.method!r} keeps no survey frames to calibrate `located` "
                            "with; rebuild it with robust=true")
        if tuple(shape) == tuple(gmap.frame_size):
            kept, fewest = len(gmap.extras["null_frames"]), min_null_samples(self.config.false_location_rate)
            if kept < fewest:
                raise UserError(f"whole-frame queries: the map keeps {kept} survey frames, fewer than the {fewest} "
                                f"distinct null samples a false-location rate of {self.config.false_location_rate} "
                                "needs; rebuild it with a smaller null_frame_step or raise false_location_rate")
            return min(self.config.null_queries, kept)
        return self.config.null_queries

    def null_scores(self, gmap: GroundMap, shape: tuple[int, int], part: slice = slice(None)) -> list[float]:
        """Scores of null crops of the kept survey frames (``part`` of :meth:`null_count`), each
        located by :meth:`match` with its true neighbourhood excluded (never evaluation queries)."""
        count = self.null_count(gmap, shape)
        index = np.asarray(gmap.extras["null_frame_index"], np.int64)

        def score_elsewhere(crop, centre):
            found = self.match(gmap, to_gray(crop), away_from=centre)
            return 0.0 if found is None else found.score

        return null_crop_scores(score_elsewhere, list(gmap.extras["null_frames"]), gmap.placements[index],
                                tuple(shape), count, seed=0, part=part)

    def _calibration(self, scores) -> Calibration:
        return calibrate_scores(scores, self.config.false_location_rate, tail_confidence=self.config.null_confidence)

    def located_threshold(self, gmap: GroundMap, shape: tuple[int, int]) -> float:
        """The threshold for ``shape``: saved with the map, else calibrated once per process.

        Either is keyed on the locate-time config (:func:`methods.config.locate_identity`): the null
        samples are located with it, so another rate, grid or search breadth calibrates anew.
        """
        identity = locate_identity(self.config)
        key = ("located_threshold", tuple(shape), identity)
        if key not in gmap.cache:
            saved = gmap.meta.get("located_thresholds", {}).get(shape_label(shape))
            if saved and saved.get("locate") == identity:
                gmap.cache[key] = float(saved["threshold"])
            else:
                gmap.cache[key] = self.calibrate(gmap, shape).threshold
        return gmap.cache[key]

    def _locate_robust(self, gmap: GroundMap, gray: np.ndarray, window, *, tracked: bool) -> Estimate:
        if self.config.located_rule == "distinct" and tracked:
            # A tracking window holds no rivals to stand out from: the prior made the claim, the first
            # answer stands, and the tracker's own tests (score, confidence, edge) judge it.
            found = self.match(gmap, gray, window=window, rate=math.inf)
            located = found is not None
        elif self.config.located_rule == "distinct":
            # Each global search (unturned, then each fallback turn) is one test: together they keep the rate.
            rate = self.config.false_location_rate / (1 + len(self.config.fallback_degrees))
            found = self.match(gmap, gray, window=window, rate=rate, rivals=RIVALS)
            located = found is not None and found.chance < rate
        else:
            threshold = self.located_threshold(gmap, gray.shape)
            found = self.match(gmap, gray, window=window, threshold=threshold)
            located = found is not None and found.score > threshold
        if found is None:
            return Estimate.not_located(reason="no placement of the query scores above 0")
        confidence = min(max(1.0 - found.second / found.score, 0.0), 1.0)
        chance = min(max(float(found.chance), 0.0), 1.0)
        if self.config.located_rule == "distinct" and not tracked:
            reason = (f"best peak {'stands' if located else 'does not stand'} out from its {RIVALS} rivals "
                      f"(chance {chance:.2g})")
        else:
            reason = ""
        return Estimate(found.x_px, found.y_px, found.yaw, found.score, confidence, located,
                        reason=reason, chance=chance if self.config.located_rule == "distinct" else None)


#: Null samples a calibration worker scores at a time (a tenth of a shape's at the default 200).
NULL_PART = 20
_WORKER: dict = {}   # in a calibration worker process: the method and the map


def _calibration_worker(method: SchwartzMethod, gmap: GroundMap) -> None:
    """Set up a calibration worker: one thread, the method and map kept for all its shapes."""
    set_fft_threads(1)
    _WORKER.update(method=method, gmap=gmap)


def _null_scores_in_worker(part) -> list[float]:
    shape, which = part
    with one_opencv_thread():
        return _WORKER["method"].null_scores(_WORKER["gmap"], shape, which)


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
