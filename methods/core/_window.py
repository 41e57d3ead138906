"""Whether a search's best place lies on the edge of its window: one test for every search.

Scores rise towards the true place, so when it lies outside a search window
the best place inside is the one nearest to it, on the window's edge, and is
no match. An edge the map's border sets is no such sign (nothing lies beyond
it). The map searchers test top-left placements of integer windows
(:mod:`methods.core._evidence`, :func:`methods.plugins._feature_method.search_window`);
the trackers test an answer's centre, within a slack of the edge, against the
window around their prediction (:mod:`methods.tracking._trust`).
"""

from __future__ import annotations

import math


def window_edge(place: tuple[float, float], window: tuple[float, float, float, float], *,
                limits: tuple[float, float] | None = None, slack: float = 0.0) -> bool:
    """Whether ``place`` lies within ``slack`` of an edge of ``window`` that ``limits`` do not set.

    Parameters
    ----------
    place : (float, float)
        ``(x, y)`` of the best place, in the window's coordinates.
    window : (x0, y0, x1, y1)
        The window, edges included.
    limits : (float, float), optional
        ``(x_max, y_max)``: the largest ``x`` and ``y`` the map allows (the
        smallest are 0); an edge at a limit is the map's border. None: no
        edge is the map's.
    slack : float
        How near an edge counts as on it.
    """
    x, y = place
    x0, y0, x1, y1 = window
    x_max, y_max = limits if limits is not None else (math.inf, math.inf)
    low = -math.inf if limits is None else 0
    return bool((x <= x0 + slack and x0 > low) or (x >= x1 - slack and x1 < x_max)
                or (y <= y0 + slack and y0 > low) or (y >= y1 - slack and y1 < y_max))
