"""The located rule: one decision, for every search, on maps and windows of any size.

A search ranks every placement of a query on one score *surface*. Whether its
best place is trusted is decided here, and only here, from the
:class:`methods.core._evidence.Evidence` the searcher gathers: the best score,
the best distinct *rivals* on the same surface (places that share no floor
with the best) and the peaks of a *null* surface, the same search with the
query's features turned by 180°. A turned query has the query's texture
statistics, anisotropy, size and feature values, so its surface is what
chance alone gives on this map, in this window, for this query, and a floor
patch turned by 180° is not on the floor (unless the floor is symmetric at
the query's scale, or the query itself is turned by about 180°; then the
turned query's few high peaks are left out, :func:`chance_tail`). The null
does not depend on how many distinct places the map holds: a map of 12
frames and a tracking window (its null widened around it) give as many null
peaks as they have placements, where the rivals run out. On a coarse
surface the searcher reads the best, the rivals and the null's upper tail
again at full resolution (:func:`methods.core._evidence.surface_evidence`),
so that all three are compared at one resolution.

Scores become ``z = −log(1 − s²)`` (:func:`chance_z`): for the normalized
correlation of a template with unrelated texture of ``n`` independent
complex samples ``s²`` follows Beta(1, n − 1), so ``z`` is exponential with
rate ``n − 1`` (in the upper tail also for real features); ``n`` is unknown.
The tail's scale and level are read from the null's peaks and from the
rivals' (:class:`Tail`), and the best's chance is the smaller of the two
tests' probabilities, each at half the rate (:meth:`NullRule.decide`).

The verdicts:

* ``window_edge``: the best place lies on an edge of a search window that the
  map's border does not set (the true place may be outside the window);
* ``not_found``: the best does not stand out from chance (chance ≥ rate);
* ``located``: the best stands out and no rival does, or every rival that
  does leaves :data:`COPY_RATIO` times more of the query unexplained (a
  partial copy);
* ``ambiguous``: the best and one or more rivals stand out alike: the floor
  holds copies; they are the candidates. A turned retry (run when the upright
  search did not pass) is also ambiguous when the earlier searches' best lies
  elsewhere and, at its own heading's score, stands out beside the retry's
  (:meth:`NullRule.beside_earlier`).

docs/beyond-the-thesis.md (section 8) says what this assumes and where it breaks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from .._estimate import Candidate
from ..core._evidence import Evidence, InlierEvidence

#: Null peaks whose spacings give the chance scale (the upper tail of the null surface) ...
NULL_PEAKS = 16
#: ... after the best few, left out (see :func:`chance_tail`).
TRIM = 3
#: Fewest null peaks a test accepts: below it the chance scale is unknown and nothing is located.
MIN_NULL_PEAKS = 4
#: Most places an ``ambiguous`` answer lists (the best first).
MAX_CANDIDATES = 5
#: A place that stands out beside the best is a partial copy, not a second answer, when it leaves at
#: least this many times more of the query unexplained (``1 − s²``) than the best: a photographed
#: floor's cloned patch (normalized correlation 0.8 against 0.98) does, an exact copy (both near the
#: same score, differing by noise and blending) does not.
COPY_RATIO = 4.0


#: What a rule decides on (``Rule.needs``): the best score and place of a search (:class:`Evidence`
#: without rivals or null) ...
PEAK = "peak"
#: ... the search's whole surface (rivals and the turned-query null, ``locate_with_evidence``) ...
SURFACE = "surface"
#: ... or a keypoint fit's inliers (:class:`methods.core._evidence.InlierEvidence`).
INLIERS = "inliers"


@dataclass(frozen=True)
class Decision:
    """The located rule's verdict on one search.

    Attributes
    ----------
    verdict : str
        One of :data:`methods._estimate.VERDICTS`.
    reason : str
        One line saying why.
    chance : float
        Probability that chance gives a best that stands out as far.
    copies : tuple of (x, y, score, chance)
        The rivals that stand out too (``ambiguous``), best first.
    """

    verdict: str
    reason: str
    chance: float
    copies: tuple = ()

    @property
    def located(self) -> bool:
        return self.verdict == "located"

    def candidates(self, best: Candidate) -> tuple[Candidate, ...]:
        """``best`` and the copies that stand out with it (an ambiguous answer's places)."""
        others = [Candidate(x, y, best.yaw, s, True, p) for x, y, s, p in self.copies]
        return (Candidate(best.x_px, best.y_px, best.yaw, best.score, True, self.chance), *others)


@runtime_checkable
class Rule(Protocol):
    """What a located rule offers a locate pipeline (:mod:`methods.locate._pipeline`).

    ``needs`` says which evidence the rule decides on (:data:`PEAK`,
    :data:`SURFACE` or :data:`INLIERS`): the pipeline gathers that and asks
    nothing else of the rule's type. A rule tested on several searches of one
    locate keeps its rate over them through :meth:`shared`.
    """

    needs: ClassVar[str]

    def decide(self, evidence) -> Decision:
        """The verdict on one search's ``evidence``."""

    def shared(self, searches: int) -> "Rule":
        """This rule for one of ``searches`` searches of a locate (the same rule when it keeps no rate)."""


def chance_z(scores) -> np.ndarray:
    """``−log(1 − s²)`` of Schwartz scores: exponentially distributed for chance matches."""
    s = np.clip(np.asarray(scores, np.float64), 0.0, 1.0 - 1e-12)
    return -np.log1p(-s * s)


@dataclass(frozen=True)
class Tail:
    """The upper tail of chance peaks: exponential of ``scale`` above ``level``, where a surface of
    the null's size holds about ``count`` chance places; ``scale`` read from ``spacings`` spacings."""

    scale: float
    level: float
    count: float
    spacings: int

    def chance(self, score: float, share: float = 1.0) -> float:
        """Probability that the best of a chance surface (``share`` of the null's size) reaches ``score``:
        ``share·count·(1 + e/β/d)^−d`` for its excess ``e`` over the level (an exponential's tail over
        an independent gamma mean of ``d`` spacings, for each place above the level)."""
        excess = max(float(chance_z([score])[0]) - self.level, 0.0)
        d = self.spacings
        return float(min(1.0, share * self.count * (1.0 + excess / self.scale / d) ** (-d)))


def chance_tail(peaks) -> Tail | None:
    """The tail of chance peaks read from ``peaks`` (a null surface's, or the rivals'), None when too few.

    The best :data:`TRIM` peaks are left out (a floor symmetric at the query's
    scale matches the turned query near the query's own place; a copy is a
    rival): the level is the next peak, and β the mean normalized spacing
    ``i·(n_i − n_{i+1})`` of the ranks from it down, exponential of scale β for
    chance peaks (Rényi). A surface like the null's then holds about
    ``TRIM + 1`` places above the level; ``count`` doubles that, for the spread
    of that number between two surfaces (on planted exponential peaks the
    test then holds its rate, ``tests/test_rules.py``).
    """
    z = np.sort(chance_z(peaks))[::-1][:TRIM + NULL_PEAKS]
    if len(z) < TRIM + MIN_NULL_PEAKS:
        return None
    ranks = np.arange(TRIM + 1, len(z))
    scale = float(np.mean(ranks * (z[TRIM:-1] - z[TRIM + 1:])))
    if scale <= 0.0:
        return None
    return Tail(scale, float(z[TRIM]), 2.0 * (TRIM + 1), len(ranks))


def unexplained_ratio(best: float, other: float) -> float:
    """How many times more of the query ``other`` leaves unexplained than ``best``: ``(1 − o²)/(1 − b²)``."""
    zb, zo = chance_z([best, other])
    return float(math.exp(max(zb - zo, 0.0)))


@dataclass(frozen=True)
class NullRule:
    """Located when the best stands out from the null surface (and from every rival that does too).

    Parameters
    ----------
    rate : float
        Accepted probability that chance is located, over all ``searches``.
    searches : int
        Searches of one locate the rate is shared among: each is tested at
        ``rate / searches`` (:attr:`per_search`).
    """

    rate: float
    searches: int = 1
    needs: ClassVar[str] = SURFACE

    @property
    def per_search(self) -> float:
        """The rate one search is tested at."""
        return self.rate / self.searches

    def shared(self, searches: int) -> "NullRule":
        return replace(self, searches=self.searches * searches)

    def decide(self, evidence: Evidence) -> Decision:
        """The verdict on ``evidence`` (see the module's docstring)."""
        if evidence.at_edge:
            return Decision("window_edge", "best place on the search window's edge: the true place may "
                                           "lie outside it", 1.0)
        if evidence.best <= 0.0:
            return Decision("not_found", "nothing matches (score 0)", 1.0)
        chance = self.chance_of(evidence)
        if chance is None:
            return Decision("not_found", f"too few null peaks ({len(evidence.null)}) and rivals "
                                         f"({len(evidence.rivals)}) to read chance from", 1.0)
        best = chance(evidence.best)
        if best >= self.per_search:
            return Decision("not_found", f"best peak does not stand out from chance (chance {best:.2g})", best)
        copies = []
        for score, (x, y) in zip(evidence.rivals, evidence.rival_places):
            rival = chance(float(score))
            if rival >= self.per_search:
                break   # rivals are best first: the rest stand out less
            copies.append((float(x), float(y), float(score), rival))
        if not copies:
            return Decision("located", f"best peak stands out from chance (chance {best:.2g}; "
                                       f"{len(evidence.null)} null peaks, {len(evidence.rivals)} rivals)", best)
        ratio = unexplained_ratio(evidence.best, copies[0][2])
        if ratio >= COPY_RATIO:
            return Decision("located", f"best peak stands out from chance (chance {best:.2g}); the next place "
                                       f"that does leaves {ratio:.0f}× more of the query unexplained", best)
        return _ambiguous(evidence.place, best, copies)

    def chance_of(self, evidence: Evidence):
        """``chance(score)`` on ``evidence``'s surface: the surer of the null's and the rivals' tests,
        each at half the rate (None when neither has enough peaks)."""
        tails = [(t, share) for t, share in ((chance_tail(evidence.null), evidence.null_share),
                                             (chance_tail(evidence.rivals), 1.0)) if t is not None]
        if not tails:
            return None
        return lambda score: min(1.0, len(tails) * min(t.chance(score, share) for t, share in tails))

    def beside_earlier(self, decision: Decision, evidence: Evidence, earlier: Evidence, apart: bool) -> Decision:
        """A turned retry's verdict (``decision`` on ``evidence``) beside the best of the earlier searches.

        A retry runs only when the earlier searches did not pass. Turned by a
        few degrees, the query can match a turned copy of a print better than
        its own place, which the retry then reads at the wrong heading and takes
        for a partial copy. So the earlier best (``apart``: sharing no floor with
        the retry's places) is judged at its own heading's score: when it stands
        out on the retry's chance and does not leave :data:`COPY_RATIO` times
        more of the query unexplained, it is one more place of an ambiguous answer.
        """
        chance = self.chance_of(evidence)
        if decision.verdict not in ("located", "ambiguous") or not apart or chance is None or earlier.best <= 0.0:
            return decision
        rival = chance(earlier.best)
        if rival >= self.per_search or unexplained_ratio(evidence.best, earlier.best) >= COPY_RATIO:
            return decision
        copy = (*map(float, earlier.place), float(earlier.best), rival)
        return _ambiguous(evidence.place, decision.chance, sorted([*decision.copies, copy], key=lambda c: -c[2]))


def _ambiguous(place, chance: float, copies: list) -> Decision:
    """The ``ambiguous`` verdict on the best at ``place`` and the ``copies`` that stand out with it."""
    copies = copies[:MAX_CANDIDATES - 1]
    places = " and ".join(f"({x:.0f}, {y:.0f})" for x, y in [place, *[c[:2] for c in copies]])
    return Decision("ambiguous", f"{1 + len(copies)} places match: {places}", chance, tuple(copies))


@dataclass(frozen=True)
class ThresholdRule:
    """Located when the score passes a threshold calibrated on null searches of survey frames
    (:mod:`methods.locate._calibration`; no preset uses it any more)."""

    threshold: float
    needs: ClassVar[str] = PEAK

    def shared(self, searches: int) -> "ThresholdRule":
        return self   # calibrated on the whole locate's null samples

    def decide(self, evidence: Evidence) -> Decision:
        if evidence.at_edge:
            return Decision("window_edge", "best place on the search window's edge", 1.0)
        if evidence.best > self.threshold:
            return Decision("located", f"score {evidence.best:.4f} above the calibrated {self.threshold:.4f}", 0.0)
        return Decision("not_found", f"score {evidence.best:.4f} not above the calibrated "
                                     f"{self.threshold:.4f}", 1.0)


@dataclass(frozen=True)
class BestPeakRule:
    """The thesis's answer: the best peak is the place, except on a tracking window's edge."""

    needs: ClassVar[str] = PEAK

    def shared(self, searches: int) -> "BestPeakRule":
        return self

    def decide(self, evidence: Evidence) -> Decision:
        if evidence.at_edge:
            return Decision("window_edge", "best place on the search window's edge", 1.0)
        if evidence.best <= 0.0:
            return Decision("not_found", "nothing matches (score 0)", 1.0)
        return Decision("located", "the best peak is the answer (no located test)", 0.0)


@dataclass(frozen=True)
class InlierRule:
    """A keypoint method's answer (ORB): a similarity fitted to enough inlier matches, at the map's
    scale, inside its window."""

    min_inliers: int
    max_scale_change: float
    needs: ClassVar[str] = INLIERS

    def shared(self, searches: int) -> "InlierRule":
        return self

    def decide(self, evidence: InlierEvidence) -> Decision:
        inliers, scale = evidence.inliers, evidence.scale
        if inliers < self.min_inliers:
            return Decision("not_found", f"{inliers} inlier matches, fewer than {self.min_inliers}", 1.0)
        if abs(scale - 1.0) > self.max_scale_change:
            return Decision("not_found", f"the fitted scale {scale:.3f} is more than {self.max_scale_change:.0%} "
                                         "off the map's", 1.0)
        if not evidence.inside:
            return Decision("window_edge", "the fitted place lies outside the search window", 1.0)
        return Decision("located", f"{inliers} inlier matches agree on the place", 0.0)
