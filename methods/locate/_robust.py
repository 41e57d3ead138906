"""The robust locate: a query turned by a few degrees and scaled by a few percent, at about one search.

:class:`Locator` runs it for one query, one method per stage: the unturned
search (:meth:`Locator.first_place`), the refinement of yaw and scale around
it (:meth:`Locator.refine_by_phase` or :meth:`Locator.refine_by_grid`) and,
only while nothing passes the located rule, turned global searches
(:meth:`Locator.fallbacks`), and global searches at given headings
(:meth:`Locator.turned_searches`, the any-heading stage's). The yaw tools are
:mod:`methods.locate._yaw`; every search's verdict comes from one located
rule (:mod:`methods.locate._rules`). :class:`RobustRefine` is the whole of
it as a locate pipeline's refinement (:mod:`methods.locate._pipeline`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import cv2
import numpy as np

from .._estimate import margin_confidence
from ..core._climb import climb
from ..core._evidence import Evidence
from ..core._peaks import Peak
from ..core._stopwatch import deciding
from ._pipeline import Match
from ._rules import SURFACE, Decision, Rule
from ._yaw import SAMPLE_STRIDE, rotation_search, tensor_yaw, turn_features, upright_view, warp_view

#: Turns (radians) above which a turned search's template is the query's upright view
#: (:func:`methods.locate._yaw.upright_view`) rather than its features moved with a margin.
UPRIGHT_TURN = math.radians(10.0)

#: How settled a match's verdict is: a located or ambiguous search ends the stages.
_SETTLED = {"located": 2, "ambiguous": 1}


@dataclass(frozen=True)
class TurnedMatch:
    """Where a turned and scaled query lies in the map.

    Attributes
    ----------
    x_px, y_px : float
        Map position of the query's centre.
    yaw, scale : float
        The query's yaw relative to the map (radians) and its scale (floor
        size of a query pixel in map pixels).
    score : float
        Schwartz score of the turned-back query at its place.
    second : float
        Score of the next distinct place in the first (unturned) search.
    decision : Decision, optional
        The located rule's verdict on the global (or window) search that
        found this place (:mod:`methods.locate._rules`); None when not tested.
    """

    x_px: float
    y_px: float
    yaw: float
    scale: float
    score: float
    second: float
    decision: Decision | None = None

    @property
    def chance(self) -> float:
        """The decision's chance probability (1 when not tested)."""
        return 1.0 if self.decision is None else self.decision.chance


def _margin(shape: tuple[int, int], spread: float) -> int:
    """Border (px) to drop from a query turned/scaled by ``spread`` (radians or relative scale) so
    no reflected pixel remains, keeping at least 8 px of template."""
    h, w = shape
    return max(0, min(int(np.ceil(0.5 * max(h, w) * spread)) + 1, (min(h, w) - 8) // 2))


def overlapping_placements(centre: tuple[float, float], template_shape: tuple[int, int]
                           ) -> tuple[int, int, int, int]:
    """Inclusive range ``(x0, y0, x1, y1)`` of top-left placements whose window overlaps the window
    centred on ``centre``: what a null sample of a false location must not answer."""
    th, tw = template_shape
    x0, y0 = centre[0] - (tw - 1) / 2.0, centre[1] - (th - 1) / 2.0
    return (math.floor(x0 - tw) + 1, math.floor(y0 - th) + 1, math.ceil(x0 + tw) - 1, math.ceil(y0 + th) - 1)


class Locator:
    """Locate one query that may be turned by a few degrees, at the cost of about one global search.

    1. :meth:`first_place`: one unturned global (or tracking-window) search
       gives the place; with ``analytic_yaw`` (orientation-tensor features)
       its yaw comes from the phase of the match (:func:`tensor_yaw`), its
       place is polished by the features turned back by that yaw
       (:meth:`polished`; not for null samples, whose place does not
       matter), and the answer is final when it passes: its score beats a
       :class:`ThresholdRule`, or a :class:`NullRule` finds the search's
       best located or ambiguous (:mod:`methods.locate._rules`);
    2. with a threshold (not with the null rule: a window search raises the
       score, not how far the global search's peak stood out), around it
       (± ``radius_px``) the query is turned back and searched in
       that tiny window (each well under a millisecond; with ``analytic_yaw``
       its features are moved, :func:`turn_features`, instead of computed
       again from a warped picture):

       - :meth:`refine_by_phase` (``analytic_yaw``): once by the phase's yaw
         (final when it passes), then at each of ``scales``, refined by a
         parabola and searched once more;
       - :meth:`refine_by_grid` (otherwise): by each of ``yaws``; the best
         yaw is refined by a parabola, then climbed at half the step until it
         is the best of three and refined by their parabola, then the scale
         the same way over ``scales`` (at the evaluated yaw), and the query
         searched once more at the refined yaw and scale;
    3. :meth:`fallbacks`: only when no match so far passes (or when neither
       ``threshold`` nor ``rate`` is given, as for null samples) the global search is
       repeated with the query turned back by each of ``fallback_yaws``
       (bigger turns; moved features again with ``analytic_yaw``), each
       refined as in 2.

    The answer (:meth:`locate`) is the best-scoring passing match, else the
    best-scoring match of every stage evaluated, and a stage is skipped only
    once a match has passed. With a threshold, a query passes exactly when
    the maximum over all stages passes, which is
    the score of a null sample (``away_from`` set, no rule: every
    stage runs): a calibrated threshold keeps its false-location rate.

    Parameters
    ----------
    searcher : methods.core.search.MapSearcher
        Searcher of the map's feature image.
    features : callable
        The method's ``features(gray)``.
    gray : ndarray
        float32 gray query.
    window : (x0, y0, x1, y1), optional
        Top-left placements of the unturned query to search (tracking); default all.
    coarse, candidates
        Options of the global searches (see ``MapSearcher.locate``).
    yaws : sequence of float
        Evenly spaced yaw offsets (radians, increasing) tried around each
        first place; with ``analytic_yaw``, the phase's yaw is clipped to
        their span widened by three half steps.
    scales : sequence of float
        Evenly spaced scales tried (increasing).
    radius_px : int
        Half-width of the window searched around a first place.
    fallback_yaws : sequence of float
        Yaws (radians) of the extra global searches.
    rule : Rule, optional
        The located rule (:mod:`methods.locate._rules`): a search whose
        verdict is located (or ambiguous) ends the stages. A rule that needs
        the search's surface (``needs == SURFACE``, the null rule) decides on
        each global search, one test each (the caller shares its rate among
        them); any other decides on a match's score. None: nothing passes and
        every stage runs (a null sample).
    away_from : (float, float), optional
        True map position of the query's centre: every placement
        overlapping it is ignored (a null sample of a false location).
    analytic_yaw : bool
        The features' phase is ``arg I20`` (I20/|I11|): take the yaw from it.
    """

    def __init__(self, searcher, features: Callable[[np.ndarray], np.ndarray], gray: np.ndarray, *,
                 window=None, coarse: bool = True, candidates: int = 4,
                 yaws: Sequence[float] = tuple(np.radians((-2.0, 0.0, 2.0))),
                 scales: Sequence[float] = (0.98, 1.0, 1.02), radius_px: int = 6,
                 fallback_yaws: Sequence[float] = tuple(np.radians((-3.0, 3.0))),
                 rule: Rule | None = None,
                 away_from: tuple[float, float] | None = None, analytic_yaw: bool = False):
        self.searcher, self.features, self.gray = searcher, features, gray
        self.window, self.coarse, self.candidates = window, coarse, candidates
        self.yaws, self.scales, self.radius_px, self.fallback_yaws = yaws, scales, radius_px, fallback_yaws
        self.rule, self.away_from, self.analytic_yaw = rule, away_from, analytic_yaw
        self.by_surface = rule is not None and rule.needs == SURFACE
        self.spread = max(abs(float(v)) for v in yaws) + max(abs(float(s) - 1.0) for s in scales)
        self.step = 0.5 * (float(yaws[1]) - float(yaws[0])) if len(yaws) > 1 else 0.0
        self.max_turn = max(abs(float(v)) for v in yaws) + 3.0 * self.step
        self.query = features(gray)
        self.offered: list[TurnedMatch] = []   # every answer a stage offers; the best is returned
        self.earlier = None   # the best-scoring earlier search's evidence, beside which each retry is judged

    def locate(self) -> TurnedMatch | None:
        """Run the stages; the best match offered, or None when nothing matched at all (zero score)."""
        self.first_place(self.query, 0, 0.0)
        self.fallbacks()
        return self.answer()

    def answer(self) -> TurnedMatch | None:
        """The best match offered so far: the most settled verdict, then the best score (None: nothing)."""
        matches = [m for m in self.offered if m.score > 0.0]
        return max(matches, key=lambda m: (self.settled(m), m.score)) if matches else None

    def settled(self, match: TurnedMatch) -> int:
        """2 when ``match`` passes the rule (located), 1 when its search was ambiguous, else 0."""
        if self.rule is not None and not self.by_surface:
            return _SETTLED.get(self.rule.decide(Evidence(match.score, (match.x_px, match.y_px))).verdict, 0)
        return 0 if match.decision is None else _SETTLED.get(match.decision.verdict, 0)

    def passes(self, match: TurnedMatch) -> bool:
        """Whether ``match`` ends the stages: located, or its floor's copies found (ambiguous)."""
        return self.settled(match) > 0

    def passed(self) -> bool:
        """Whether a match offered so far passes (the remaining stages are skipped)."""
        return any(self.passes(m) for m in self.offered)

    def first_place(self, template: np.ndarray, margin: int, seed_yaw: float) -> None:
        """Stage 1 (and each fallback's start): search ``template`` (the query turned back by
        ``seed_yaw``, ``margin`` dropped) in the window or the whole map, then refine around it."""
        window = None if self.window is None else tuple(v + margin for v in self.window)
        first, decision = self.best_place(template, window)
        if first.score <= 0.0:
            return
        first_h, first_w = template.shape
        if not self.analytic_yaw:
            self.refine_by_grid(first, first_w, first_h, seed_yaw, decision)
            return
        turn = min(max(tensor_yaw(template, self.searcher.image, first, stride=SAMPLE_STRIDE), -self.max_turn),
                   self.max_turn)
        yaw = seed_yaw + turn
        self.offered.append(TurnedMatch(first.x + (first_w - 1) / 2.0, first.y + (first_h - 1) / 2.0, yaw, 1.0,
                                        float(first.score), float(first.second), decision))
        if self.away_from is None:   # the place only (a null sample needs only the score)
            self.offered[-1] = self.polished(template, first, turn, self.offered[-1], window)
        if not self.passed() and not self.by_surface:
            self.refine_by_phase(first, first_w, first_h, yaw, decision)

    def best_place(self, template: np.ndarray, window) -> tuple[Peak, Decision | None]:
        """Best top-left place of ``template`` in ``window`` (or away from ``away_from``: a null sample),
        and the null rule's decision on that search (None without one)."""
        if self.by_surface:
            peak, evidence = self.searcher.locate_with_evidence(template, window=window, coarse=self.coarse,
                                                                candidates=self.candidates)
            with deciding():
                decision = self.rule.decide(evidence)
            earlier = self.earlier
            if earlier is None or evidence.best > earlier.best:
                self.earlier = evidence
            if earlier is None:
                return peak, decision
            h, w = self.gray.shape
            places = [evidence.place, *[c[:2] for c in decision.copies]]
            apart = all(abs(x - earlier.place[0]) >= w or abs(y - earlier.place[1]) >= h for x, y in places)
            with deciding():
                return peak, self.rule.beside_earlier(decision, evidence, earlier, apart=apart)
        exclude = None if self.away_from is None else overlapping_placements(self.away_from, template.shape)
        return self.searcher.locate(template, window=window, coarse=self.coarse, candidates=self.candidates,
                                    exclude=exclude), None

    def polished(self, template: np.ndarray, first: Peak, turn: float, match: TurnedMatch,
                 window) -> TurnedMatch:
        """``match`` at the place the query's features, turned back by ``turn``, climb to from ``first``.

        The unturned match of a turned query lies a little off its place (on the
        default dataset the bench's median error at 120×160 fell from 0.31 to
        0.18 mm with this, docs/performance.md). The score stays the unturned
        one (what the located threshold was calibrated on).
        """
        h, w = template.shape
        margin = _margin((h, w), abs(turn))
        turned = turn_features(template, turn, margin=margin, stride=SAMPLE_STRIDE)
        inner = None if window is None else tuple(v + margin for v in window)
        peak = self.searcher.climb(turned, first.shifted(margin, margin), window=inner, stride=SAMPLE_STRIDE)
        if peak.score <= 0.0:
            return match
        return replace(match, x_px=peak.x - margin + (w - 1) / 2.0, y_px=peak.y - margin + (h - 1) / 2.0)

    def refine_by_phase(self, first: Peak, first_w: int, first_h: int, yaw: float, decision) -> None:
        """Stage 2 with the phase's yaw: the query turned back by it, then the best of ``scales``."""
        h, w = self.gray.shape
        match_at = self.window_search(first, first_w, first_h, _margin((h, w), abs(yaw) + self.spread), decision)
        self.offered.append(match_at(yaw, 1.0))
        if self.offered[-1].score > 0.0 and not self.passed():
            scale = rotation_search(lambda _a, s: match_at(yaw, s).score, [yaw], scales=self.scales).scale
            self.offered.append(match_at(yaw, scale))

    def refine_by_grid(self, first: Peak, first_w: int, first_h: int, seed_yaw: float, decision) -> None:
        """Stage 2 by search: the best of ``yaws`` around ``seed_yaw``, climbed at half the step, then of ``scales``."""
        h, w = self.gray.shape
        match_at = self.window_search(first, first_w, first_h, _margin((h, w), abs(seed_yaw) + self.spread),
                                      decision)
        yaw = rotation_search(lambda a, _s: match_at(a, 1.0).score, [seed_yaw + float(v) for v in self.yaws]).yaw
        step = self.step
        fine_yaw = [yaw]

        def finer(centre: float) -> float | None:
            # a parabola over the coarse grid is biased near its ends: climb at half the step until
            # the middle of three yaws is the best, then refine by their parabola
            fine = rotation_search(lambda a, _s: match_at(a, 1.0).score, [centre - step, centre, centre + step])
            fine_yaw[0] = fine.yaw
            best = int(np.argmax(fine.scores[:, 0]))
            return None if best == 1 else centre + (best - 1) * step

        centre = climb(yaw, finer, moves=3 if step else 0)
        # scales at the evaluated centre yaw (its scale-1 score is cached), then one search at the refined pair
        scale = rotation_search(lambda _a, s: match_at(centre, s).score, [centre], scales=self.scales).scale
        self.offered.append(match_at(fine_yaw[0], scale))

    def fallbacks(self) -> None:
        """Stage 3: while nothing passes, the global search with the query turned back by each fallback yaw."""
        self.turned_searches(self.fallback_yaws)

    def turned_searches(self, yaws) -> None:
        """While nothing passes, the global (or window) search of the query turned back by each of
        ``yaws``: by moved features (small turns), or its upright view (:func:`upright_view`)."""
        h, w = self.gray.shape
        for seed_yaw in (float(v) for v in yaws):
            if self.passed():
                break
            if abs(seed_yaw) > UPRIGHT_TURN:
                self.first_place(self.features(upright_view(self.gray, seed_yaw)), 0, seed_yaw)
                continue
            m = _margin((h, w), abs(seed_yaw))
            turned = self.turned_back(seed_yaw, 1.0, m, phase=True, interpolation=cv2.INTER_LANCZOS4)
            self.first_place(turned, m, seed_yaw)

    def turned_back(self, yaw: float, scale: float, margin: int, *, phase: bool = False,
                    interpolation: int = cv2.INTER_CUBIC) -> np.ndarray:
        """The query's features turned back by ``yaw`` and ``scale``, ``margin`` dropped: orientation
        features moved (:func:`turn_features`; ``phase`` as there), others computed again from the
        picture warped with ``interpolation``."""
        if self.analytic_yaw:
            return turn_features(self.query, yaw, scale=scale, margin=margin, phase=phase)
        h, w = self.gray.shape
        warped = (warp_view(self.gray, -yaw, 1.0 / scale, interpolation=interpolation)
                  if (yaw or scale != 1.0) else self.gray)
        return self.features(warped)[margin:h - margin, margin:w - margin]

    def window_search(self, first: Peak, first_w: int, first_h: int, margin: int, decision):
        """``match_at(yaw, scale)``: the query turned back, searched ± ``radius_px`` around ``first``."""
        h, w = self.gray.shape
        th, tw = h - 2 * margin, w - 2 * margin
        cx, cy = first.x + (first_w - 1) / 2.0, first.y + (first_h - 1) / 2.0
        x0, y0 = cx - (tw - 1) / 2.0, cy - (th - 1) / 2.0
        r = self.radius_px
        near = (x0 - r, y0 - r, x0 + r, y0 + r)

        @functools.lru_cache(maxsize=None)
        def match_at(yaw: float, scale: float) -> TurnedMatch:
            peak = self.searcher.locate(self.turned_back(yaw, scale, margin), window=near, coarse=False)
            return TurnedMatch(peak.x + (tw - 1) / 2.0, peak.y + (th - 1) / 2.0, yaw, scale,
                               float(max(peak.score, 0.0)), float(first.second), decision)

        return match_at


@dataclass(frozen=True)
class RobustRefine:
    """The robust stages as a locate pipeline's refinement (:class:`methods.locate._pipeline.Refine`).

    :class:`Locator` with these grids on the pipeline's searcher and rule,
    then, while nothing passes, a search at the heading ``heading`` proposes
    (the any-heading stage, :mod:`methods.locate._any_heading`):
    ``heading(gray, window, away_from)`` gives a yaw, or None.
    """

    features: Callable[[np.ndarray], np.ndarray]
    yaws: tuple
    scales: tuple
    radius_px: int
    fallback_yaws: tuple
    analytic_yaw: bool = False
    heading: Callable | None = None

    def match(self, pipeline, query, window, rule: Rule) -> Match:
        """The best match of the stages, with the verdict of the search that found it."""
        found = self.turned(pipeline.searcher, query.gray, window, rule, coarse=pipeline.coarse,
                            candidates=pipeline.candidates)
        if found is None:
            return Match.nothing(reason="no placement of the query scores above 0")
        return Match(found.x_px, found.y_px, found.yaw, found.score, margin_confidence(found.score, found.second),
                     Evidence(found.score, (found.x_px, found.y_px)), found.decision)

    def turned(self, searcher, gray: np.ndarray, window, rule: Rule | None, *, coarse: bool, candidates: int,
               away_from: tuple[float, float] | None = None) -> TurnedMatch | None:
        """The stages' answer (:meth:`Locator.answer`); ``rule`` None and ``away_from`` for a null sample."""
        locator = Locator(searcher, self.features, gray, window=window, coarse=coarse, candidates=candidates,
                          yaws=self.yaws, scales=self.scales, radius_px=self.radius_px,
                          fallback_yaws=self.fallback_yaws, rule=rule, away_from=away_from,
                          analytic_yaw=self.analytic_yaw)
        locator.locate()
        if self.heading is not None and not locator.passed():
            yaw = self.heading(gray, window, away_from)
            if yaw is not None:
                locator.turned_searches([yaw])
        return locator.answer()
