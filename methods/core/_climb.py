"""Hill climbing on a score, the one loop every local refinement shares.

A climb moves from a place to the best of its neighbourhood until the place
itself is the best (or it runs out of moves). The map searcher climbs on
single scalar products (a turned-back query from its unturned place, the
seeds of a smooth map) and with FFT boxes (a box moved while its best lies on
its edge); the robust locate climbs in yaw at half its grid step.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable, Sequence


def climb(start: Hashable, step: Callable[[Hashable], Hashable | None], *, moves: int) -> Hashable:
    """Follow ``step`` from ``start`` for at most ``moves`` moves.

    Parameters
    ----------
    start : hashable
        The first place (a placement ``(row, column)``, a yaw, ...).
    step : callable
        ``step(place)`` returns the next place, or None (or ``place`` itself)
        when ``place`` is the best of its neighbourhood.
    moves : int
        Most moves.

    Returns
    -------
    The place where the climb stopped.
    """
    place = start
    for _ in range(moves):
        following = step(place)
        if following is None or following == place:
            break
        place = following
    return place


class ScoreCache:
    """Scores of places, each computed once, new places in one batch (``score_many(places)``).

    A climb revisits the places around its path; a batch of new places costs
    one stacked scalar product instead of one call per place.
    """

    def __init__(self, score_many: Callable[[list], Sequence[float]]):
        self._score_many = score_many
        self.known: dict = {}

    def add(self, places: Iterable[Hashable]) -> None:
        """Score the places not scored yet, in one batch."""
        new = [p for p in dict.fromkeys(places) if p not in self.known]
        if new:
            self.known.update(zip(new, self._score_many(new)))

    def __getitem__(self, place: Hashable) -> float:
        self.add([place])
        return self.known[place]

    def best(self, places: Sequence[Hashable], centre: Hashable) -> Hashable:
        """The best-scoring of ``places`` (scored first if need be); ``centre`` wins a tie."""
        self.add(places)
        return max(places, key=lambda p: (self.known[p], p == centre))
