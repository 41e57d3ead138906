"""The located rule: one decision, for every search, on maps and windows of any size.

A search ranks every placement of a query on one score *surface*. Whether its
best place is trusted is decided here, and only here, from the
:class:`methods.core.evidence.Evidence` the searcher gathers (the best's
score, how many placements the search covered, the query's chance scale and
the rivals that score near the best) and from the map's *chance model*
(:class:`methods.locate.chance_model.ChanceModel`), learned when the map was
built: the tail of chance scores per placement, from map patches searched
against the map away from their own place, and the spread of a true match's
score, from the survey's own overlapping frames. Nothing is searched for the
decision: a whole map, a tile, a ``--near`` window and a tracking window are
answered by the same model, scaled to the placements each covers.

The verdicts:

* ``window_edge``: the best place lies on an edge of a search window that the
  map's border does not set (the true place may be outside the window);
* ``not_found``: the best does not stand out from chance (chance ≥ rate);
* ``located``: the best stands out and no other place that stands out
  scores within a true match's spread of it (a partial copy, which explains
  the query clearly less well, is not a second answer);
* ``ambiguous``: another place stands out and scores within that spread:
  the floor holds copies; they are the candidates. A turned retry (run when
  the upright search did not pass) is also ambiguous when the earlier
  searches' best lies elsewhere and, at its own heading's score, stands out
  and lies within the spread of the retry's best
  (:meth:`ChanceRule.beside_earlier`).

docs/beyond-the-thesis.md (section 8) says what this assumes and where it breaks.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundmap.methods.core.evidence import Evidence, chance_z
from groundmap.methods.estimate import Candidate

from .chance_model import ChanceModel

#: Most places an ``ambiguous`` answer lists (the best first).
MAX_CANDIDATES = 5


@dataclass(frozen=True)
class Decision:
    """The located rule's verdict on one search.

    Attributes
    ----------
    verdict : str
        One of :data:`methods.estimate.VERDICTS`.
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


@dataclass(frozen=True)
class ChanceRule:
    """Located when the best stands out from the map's chance, and no copy scores like it.

    Parameters
    ----------
    model : ChanceModel
        The map's chance model.
    rate : float
        Accepted probability that chance is located (one search).
    placements : int, optional
        Placements the search stands for, when more than it covers (the
        windows a place index proposes stand for a search of the whole map).
    """

    model: ChanceModel
    rate: float
    placements: int | None = None

    def chance(self, evidence: Evidence, score: float) -> float:
        """Probability that chance reaches ``score`` in ``evidence``'s search."""
        n = self.placements or evidence.placements
        return self.model.chance(evidence.shape, score, evidence.power, n)

    def margin(self, shape):
        """``margin(level)``: a true match's spread in ``z`` for a query of ``shape`` on a surface
        of that pyramid level (what a searcher keeps rivals within, :func:`methods.core.evidence.surface_evidence`)."""
        return lambda level: self.model.copy_margin(shape, level)

    def like_best(self, evidence: Evidence, score: float) -> bool:
        """Whether ``score`` lies within a true match's spread below the best's (full resolution)."""
        zb, zo = chance_z([evidence.best, score])
        return bool(zo >= zb - self.model.copy_margin(evidence.shape, 0))

    def decide(self, evidence: Evidence) -> Decision:
        """The verdict on ``evidence`` (see the module's docstring)."""
        if evidence.at_edge:
            return Decision("window_edge", "best place on the search window's edge: the true place may "
                                           "lie outside it", 1.0)
        if evidence.best <= 0.0:
            return Decision("not_found", "nothing matches (score 0)", 1.0)
        best = self.chance(evidence, evidence.best)
        n = self.placements or evidence.placements
        if best >= self.rate:
            return Decision("not_found", f"best peak does not stand out from the map's chance (chance {best:.2g} "
                                         f"over {n} placements)", best)
        copies = []
        for score, (x, y) in zip(evidence.rivals, evidence.rival_places):
            if not self.like_best(evidence, float(score)):
                break   # rivals are best first: the rest score lower still
            rival = self.chance(evidence, float(score))
            if rival < self.rate:
                copies.append((float(x), float(y), float(score), rival))
        if not copies:
            return Decision("located", f"best peak stands out from the map's chance (chance {best:.2g} over "
                                       f"{n} placements); no other place scores like a true match", best)
        return _ambiguous(evidence.place, best, copies)

    def beside_earlier(self, decision: Decision, evidence: Evidence, earlier: Evidence, apart: bool) -> Decision:
        """A turned retry's verdict (``decision`` on ``evidence``) beside the best of the earlier searches.

        A retry runs only when the earlier searches did not pass. Turned by a
        few degrees, the query can match a turned copy of a print better than
        its own place, which the retry then reads at the wrong heading. So the
        earlier best (``apart``: sharing no floor with the retry's places) is
        judged at its own heading's score: when it stands out on the retry's
        chance and lies within a true match's spread of the retry's best, it
        is one more place of an ambiguous answer.
        """
        if decision.verdict not in ("located", "ambiguous") or not apart or earlier.best <= 0.0:
            return decision
        rival = self.chance(evidence, earlier.best)
        if rival >= self.rate or not self.like_best(evidence, earlier.best):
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
    (:mod:`methods.locate.calibration`; no preset uses it any more)."""

    threshold: float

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

    def decide(self, inliers: int, scale: float, inside: bool) -> Decision:
        if inliers < self.min_inliers:
            return Decision("not_found", f"{inliers} inlier matches, fewer than {self.min_inliers}", 1.0)
        if abs(scale - 1.0) > self.max_scale_change:
            return Decision("not_found", f"the fitted scale {scale:.3f} is more than {self.max_scale_change:.0%} "
                                         "off the map's", 1.0)
        if not inside:
            return Decision("window_edge", "the fitted place lies outside the search window", 1.0)
        return Decision("located", f"{inliers} inlier matches agree on the place", 0.0)
