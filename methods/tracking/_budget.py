"""A lost tracker's global searches within the camera's time, and a warning when nothing is ever found.

A whole-map search costs tens to hundreds of milliseconds (more on a map it
does not match: every fallback turn and the any-heading stage run), a frame
comes every 33 ms. :class:`SearchBudget` lets the searches of a tracker that
has no anchored hypothesis take at most :data:`SEARCH_SHARE` of the time the
camera's stamps give, so the tracker keeps the camera's rate and searches
again as soon as its budget allows; after a tracked stretch a kidnapped
robot's first searches run at once (the budget saved, up to
:data:`SAVED_S`). :class:`MismatchWatch` warns once, in one line, when for
:data:`WARN_AFTER_S` of stamps nothing has been located: the drive may not
be over this map.
"""

from __future__ import annotations

import warnings
from collections import Counter

#: Share of the camera's time (the frames' stamps) that global searches may take.
SEARCH_SHARE = 0.5
#: Search time saved up at most (s): after a tracked stretch, this much is spent at once.
SAVED_S = 0.5
#: A frame interval assumed before two stamps give one, s (30 Hz).
DEFAULT_FRAME_S = 1.0 / 30.0
#: Stamps (s) with nothing located before the mismatch warning.
WARN_AFTER_S = 3.0


class SearchBudget:
    """Credit of search time: earned by the camera's clock, spent by global searches."""

    def __init__(self, share: float = SEARCH_SHARE, saved_s: float = SAVED_S):
        self.share, self.saved_s = float(share), float(saved_s)
        self.credit = self.saved_s
        self._last_stamp: int | None = None

    def tick(self, stamp_ns: int) -> None:
        """A frame stamped ``stamp_ns`` came: the budget earns its share of the interval."""
        interval = DEFAULT_FRAME_S if self._last_stamp is None else max(0.0, (stamp_ns - self._last_stamp) * 1e-9)
        self._last_stamp = int(stamp_ns)
        self.credit = min(self.saved_s, self.credit + self.share * min(interval, self.saved_s))

    def allows(self) -> bool:
        """Whether a search may start now (any credit left: one search may overdraw it)."""
        return self.credit > 0.0

    def spend(self, seconds: float) -> None:
        self.credit -= float(seconds)


class MismatchWatch:
    """Counts what the global searches saw while nothing was located; warns once, in one line.

    Parameters
    ----------
    after_s : float
        Stamps with nothing located before the warning.
    """

    def __init__(self, after_s: float = WARN_AFTER_S):
        self.after_s = float(after_s)
        self.message: str | None = None
        self._since: int | None = None
        self._frames = 0
        self._verdicts: Counter = Counter()
        self._best = 0.0

    def frame(self, stamp_ns: int, located: bool, searched: list) -> None:
        """One frame: whether anything was located (a confirmed or newly born anchored place) and the
        global answers (:class:`Estimate`) it searched."""
        if located:
            self._since, self._frames = None, 0
            self._verdicts.clear()
            self._best = 0.0
            return
        if self._since is None:
            self._since = int(stamp_ns)
        self._frames += 1
        for found in searched:
            self._verdicts[found.verdict] += 1
            self._best = max(self._best, float(found.score))
        waited = (stamp_ns - self._since) * 1e-9
        if self.message is None and waited >= self.after_s:
            self.message = self._say(waited)
            warnings.warn(self.message, stacklevel=2)

    def _say(self, waited: float) -> str:
        seen = ", ".join(f"{v} {n}" for v, n in self._verdicts.most_common()) or "no search yet"
        return (f"nothing located in {waited:.1f} s ({self._frames} frames; {sum(self._verdicts.values())} "
                f"whole-map searches: {seen}; best score {self._best:.2f}): the drive may not match this map")
