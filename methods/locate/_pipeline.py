"""A locate composed of parts: search → (propose) → (refine) → decide.

A method's locate is a :class:`LocatePipeline` of a searcher
(:mod:`methods.core._protocol`), a located rule (:class:`methods.locate._rules.Rule`),
optionally a *proposal* of the windows to search (a place index's, a
keypoint vote's) and a *refinement* of each search (the robust stages,
:class:`methods.locate._robust.RobustRefine`). The pipeline asks the rule
what evidence it needs (``rule.needs``) and gathers that, so no part knows
another's type: a new method is a new composition of the parts.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from .._estimate import Candidate, Estimate, margin_confidence
from ..core._evidence import Evidence
from ..core._peaks import Peak
from ..core._window import window_edge
from ._rules import INLIERS, PEAK, SURFACE, Decision, Rule


@dataclass(frozen=True)
class Query:
    """One picture to locate, and where.

    Attributes
    ----------
    gray : ndarray
        float32 gray picture.
    window
        The placements to search, in the searcher's terms (top-left
        ``(x0, y0, x1, y1)``; a keypoint fit's ``(x, y, radius)``).
    map_shape : (int, int)
        ``(H, W)`` of the map.
    prepare : callable
        ``prepare(gray)``: the query in the searcher's terms (its features,
        or keypoints); computed once, on first use (:attr:`template`).
    tracked : bool
        The window is a tracking window: a best place on its edge is no match.
    """

    gray: np.ndarray
    window: object
    map_shape: tuple[int, int]
    prepare: Callable
    tracked: bool = False

    @functools.cached_property
    def template(self):
        """``prepare(gray)``."""
        return self.prepare(self.gray)


@dataclass(frozen=True)
class Match:
    """What a search (and its refinement) found, before the rule decides.

    Attributes
    ----------
    x_px, y_px, yaw, score, confidence
        As in :class:`methods._estimate.Estimate`; ``x_px`` is NaN when the
        search found no place (:meth:`nothing`).
    evidence
        What the rule decides on (of the kind its ``needs`` names).
    decision : Decision, optional
        The rule's verdict, when a stage of the search already took it.
    reason : str
        Why there is no place (:meth:`nothing`).
    """

    x_px: float
    y_px: float
    yaw: float
    score: float
    confidence: float
    evidence: object = None
    decision: Decision | None = None
    reason: str = ""

    @classmethod
    def nothing(cls, score: float = 0.0, reason: str = "") -> "Match":
        """No place to decide on (``score`` the best there was)."""
        return cls(math.nan, math.nan, 0.0, score, 0.0, reason=reason)

    @property
    def placed(self) -> bool:
        return math.isfinite(self.x_px)


def peak_match(peak: Peak, query_shape: tuple[int, int], evidence: Evidence | None = None, *, window=None,
               map_shape: tuple[int, int] | None = None) -> Match:
    """The Match of a top-left placement: the query's centre there, yaw 0, confidence ``1 − second/best``.

    Without ``evidence`` (a rule that needs the peak only) it is the best
    score and place, on the edge (:func:`methods.core._window.window_edge`)
    of a tracking ``window`` (with the ``map_shape``) if one is given.
    """
    h, w = query_shape
    x, y, score = peak.x + (w - 1) / 2.0, peak.y + (h - 1) / 2.0, float(peak.score)
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(score)) or score <= 0.0:
        return Match.nothing(score)
    if evidence is None:
        edge = window is not None and window_edge((peak.ix, peak.iy), window,
                                                  limits=(map_shape[1] - w, map_shape[0] - h))
        evidence = Evidence(score, (x, y), at_edge=edge)
    return Match(x, y, 0.0, score, margin_confidence(score, peak.second), evidence)


@runtime_checkable
class Propose(Protocol):
    """Where to search: the windows a proposal gives, best first (the first located answer wins)."""

    #: Why nothing is located when the proposal gives no window.
    nothing: str

    def windows(self, query: Query) -> list:
        """The windows to search for ``query``, in the searcher's terms."""


@runtime_checkable
class Refine(Protocol):
    """A search made more of (the robust stages): the pipeline's searcher and rule, searched further."""

    def match(self, pipeline: "LocatePipeline", query: Query, window, rule: Rule) -> Match:
        """The refined match of ``query`` in ``window``, its decision taken by ``rule``."""


class LocatePipeline:
    """search → (propose) → (refine) → decide, each part asked only through its protocol.

    Parameters
    ----------
    searcher
        A :class:`methods.core._protocol.Searcher` (a rule that needs the
        search's surface: a ``SurfaceSearcher``; one that needs inliers: an
        ``InlierSearcher``).
    rule : Rule
        The located rule.
    refine : Refine, optional
        Searches each window further (the robust stages).
    propose : Propose, optional
        The windows to search; default the query's own window. Each is one
        test of the rule (``rule.shared``); the first located answer is
        taken, else the most settled, best-scoring one.
    coarse, candidates
        The searcher's options (``Searcher.locate``).
    """

    def __init__(self, searcher, rule: Rule, refine: Refine | None = None, propose: Propose | None = None, *,
                 coarse: bool = True, candidates: int = 4):
        self.searcher, self.rule, self.refine, self.propose = searcher, rule, refine, propose
        self.coarse, self.candidates = coarse, candidates

    def locate(self, query: Query) -> Estimate:
        """The decided answer for ``query``."""
        if self.propose is None:
            return self.decide(self.match(query, query.window, self.rule), self.rule)
        windows = self.propose.windows(query)
        rule = self.rule.shared(len(windows)) if windows else self.rule
        best = Estimate.not_located(reason=self.propose.nothing)
        for window in windows:
            found = self.decide(self.match(query, window, rule), rule)
            if found.located:
                return found
            best = max(best, found, key=lambda e: (e.verdict == "ambiguous", e.score))
        return best

    def match(self, query: Query, window, rule: Rule) -> Match:
        """The refined match in ``window``, or the search's: with the evidence ``rule`` needs."""
        if self.refine is not None:
            return self.refine.match(self, query, window, rule)
        return self.search(query, window, rule)

    def search(self, query: Query, window, rule: Rule) -> Match:
        """One search of ``window``, gathering the evidence ``rule.needs``."""
        if rule.needs == INLIERS:
            return self.searcher.fit(query.template, window)
        options = dict(window=window, coarse=self.coarse, candidates=self.candidates)
        if rule.needs == SURFACE:
            peak, evidence = self.searcher.locate_with_evidence(query.template, **options)
            return peak_match(peak, query.gray.shape, evidence)
        if rule.needs == PEAK:
            return peak_match(self.searcher.locate(query.template, **options), query.gray.shape,
                              window=window if query.tracked else None, map_shape=query.map_shape)
        raise ValueError(f"{type(rule).__name__}.needs is {rule.needs!r}; use one of {PEAK}, {SURFACE}, {INLIERS}")

    @staticmethod
    def decide(match: Match, rule: Rule) -> Estimate:
        """The Estimate of ``match`` with the rule's verdict (an ambiguous one lists the places that stand out)."""
        if not match.placed:
            return Estimate.not_located(match.score, reason=match.reason)
        decision = match.decision or rule.decide(match.evidence)
        estimate = Estimate(match.x_px, match.y_px, match.yaw, match.score, match.confidence,
                            verdict=decision.verdict, reason=decision.reason, chance=decision.chance)
        if decision.verdict != "ambiguous":
            return estimate
        best = Candidate(match.x_px, match.y_px, match.yaw, match.score, True)
        return replace(estimate, candidates=decision.candidates(best))
