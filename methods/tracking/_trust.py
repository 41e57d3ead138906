"""When a tracker trusts an answer found in a window around its prediction: one rule for both trackers.

A window that misses the true place still has a best peak, and among a few
hundred or thousand placements that peak can stand out from the next one
while scoring far below a true match. So a windowed answer is trusted only
when it lies off the window's edge (the true place most likely lies beyond
an answer on it, :func:`methods.core._window.window_edge` within
:data:`EDGE_PX`), stands out from the next place in the window (its
confidence, ``1 − second/best``), and scores like the answers trusted before
it. :class:`methods.tracking._tracker.Tracker` also asks that the located
rule located it; :class:`methods.tracking._bank.HypothesisTracker` trusts a
match that scores as well as its hypothesis's best, or one the rule located
and not far below it.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._estimate import Estimate
from ..core._window import window_edge

#: An answer this close (px) to the window's edge is taken for a match that lies beyond it.
EDGE_PX = 1.0


def off_edge(estimate: Estimate, centre: tuple[float, float], radius: float) -> bool:
    """Whether ``estimate`` lies more than :data:`EDGE_PX` inside the window of ``radius`` around ``centre``.

    Where the map's border clips the window the answer may lie on that
    border; it is then inside ``radius − EDGE_PX`` of the centre and stands.
    """
    offset = (estimate.x_px - centre[0], estimate.y_px - centre[1])
    return not window_edge(offset, (-radius, -radius, radius, radius), slack=EDGE_PX)


@dataclass(frozen=True)
class WindowTrust:
    """A tracker's trust in a windowed answer.

    Attributes
    ----------
    score_ratio : float
        The answer must score at least this share of the reference score
        (the previous answer's, a hypothesis's best match) ...
    located_ratio : float, optional
        ... or, when the located rule located it, this share (default: ``score_ratio``).
    min_confidence : float
        Least confidence (``1 − second/best``).
    located : bool
        Only a located answer is trusted.
    """

    score_ratio: float
    located_ratio: float | None = None
    min_confidence: float = 0.0
    located: bool = False

    def trusts(self, estimate: Estimate, centre: tuple[float, float], radius: float,
               reference: float | None = None) -> bool:
        """Whether ``estimate``, found in the window of ``radius`` around ``centre``, stands."""
        if estimate.verdict == "window_edge" or not off_edge(estimate, centre, radius):
            return False
        if estimate.score <= 0 or estimate.confidence < self.min_confidence or (self.located and not estimate.located):
            return False
        if reference is None:
            return True
        located_ratio = self.score_ratio if self.located_ratio is None else self.located_ratio
        return estimate.score >= self.score_ratio * reference or (estimate.located and
                                                                  estimate.score >= located_ratio * reference)
