"""The searcher protocols: what a locate pipeline asks of a map's searcher.

Every searcher answers :meth:`Searcher.locate` (the best placement of a
query's features); :class:`methods.plugins._phase_corr.PhaseSearcher` does no
more. :class:`methods.core._search.MapSearcher` (a map in memory,
coarse-to-fine) and :class:`methods.core._tiled_search.TiledSearcher` (a map
read in tiles, windows only) are also :class:`SurfaceSearcher`: they gather
the :class:`methods.core._evidence.Evidence` a rule that needs the search's
surface decides on, and climb and score single placements for the robust
locate (:class:`methods.locate._robust.Locator`), the any-heading stage and
the place index's window searches. A keypoint fit (ORB's) is an
:class:`InlierSearcher`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ._evidence import Evidence
from ._peaks import Peak


@runtime_checkable
class Searcher(Protocol):
    """Search of one map for the best placement of a query's features."""

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the map."""

    def locate(self, template, *, window=None, coarse: bool = True, candidates: int = 4) -> Peak:
        """Best placement of ``template`` (in a window of placements, or the whole map)."""


@runtime_checkable
class SurfaceSearcher(Searcher, Protocol):
    """Schwartz-score search of one map feature image (see :class:`methods.core._search.MapSearcher`)."""

    image: object

    def locate_with_evidence(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
                             rivals: int = 16) -> tuple[Peak, Evidence]:
        """:meth:`locate`, with the evidence the located rule decides on (rivals, the turned null)."""

    def climb(self, template, place: Peak, *, window=None, stride: int = 1, steps: int = 4) -> Peak:
        """The peak reached from ``place`` by climbing on single scalar products."""

    def scores(self, template, *, window=None) -> np.ndarray:
        """Scores of every placement (in a window)."""


@runtime_checkable
class InlierSearcher(Protocol):
    """A keypoint fit in a window (ORB's): the place, and the inliers a rule decides on."""

    def fit(self, template, window):
        """The :class:`methods.locate._pipeline.Match` of the query's keypoints ``template`` in ``window``,
        its evidence a :class:`methods.core._evidence.InlierEvidence`."""
