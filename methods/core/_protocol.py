"""The searcher protocol: what every search path asks of a map's searcher.

:class:`methods.core.search.MapSearcher` (a map in memory, coarse-to-fine)
and :class:`methods.core.tiled_search.TiledSearcher` (a map read in tiles,
windows only) both implement it, so the robust locate
(:class:`methods.locate.robust.Locator`), the any-heading stage and the place
index's window searches run on either; the located rule decides on the
:class:`methods.core.evidence.Evidence` of :meth:`Searcher.locate_with_evidence`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ._evidence import Evidence
from ._peaks import Peak


@runtime_checkable
class Searcher(Protocol):
    """Schwartz-score search of one map feature image (see :class:`methods.core.search.MapSearcher`)."""

    image: object

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the map."""

    def locate(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
               exclusion_px: float | None = None, exclude=None) -> Peak:
        """Best placement of ``template`` (in a window of placements, or the whole map)."""

    def locate_with_evidence(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
                             rivals: int = 16) -> tuple[Peak, Evidence]:
        """:meth:`locate`, with the evidence the located rule decides on (rivals, the turned null)."""

    def climb(self, template, place: Peak, *, window=None, stride: int = 1, steps: int = 4) -> Peak:
        """The peak reached from ``place`` by climbing on single scalar products."""

    def scores(self, template, *, window=None) -> np.ndarray:
        """Scores of every placement (in a window)."""
