"""Schwartz search of a map kept in tiles: each search reads only the tiles under its window.

:class:`MapSearcher` keeps the whole map and its reductions in memory, which
a floor of 100 m² does not allow (0.5 GB of features, as much again of
energy sums). :class:`TiledSearcher` answers the same windowed questions
(``locate`` in a window, ``climb``, slices of ``image``) from the region the
window covers: it reads that region's tiles (:class:`methods._tiles.TiledArray`,
through its bounded cache) and searches it with a :class:`MapSearcher` of the
region alone, every placement scored (a window of a few hundred pixels is
cheaper that way than through reduced maps). A placement's Schwartz score
depends only on the map pixels under it, so the answers are those of the
whole map's exhaustive search in the same window; only the energy floor
(placements whose window holds less than 1e-4 of the mean energy score 0:
empty canvas) is the region's mean instead of the map's.

A whole-map search has no window; the method proposes windows first (a
place index, :mod:`methods.plugins._place_index`), so this searcher refuses
``window=None``. Otherwise it answers as :class:`MapSearcher` does, the
located rule's evidence (:meth:`locate_with_evidence`) included: both are a
:class:`methods.core._protocol.SurfaceSearcher`.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ...errors import UserError
from ._evidence import RIVALS, Evidence, widened
from ._peaks import Peak
from ._search import MapSearcher


class TiledSearcher:
    """Windowed Schwartz search of a tiled feature image.

    Parameters
    ----------
    image : TiledArray or ndarray
        The map's feature image (anything sliced as ``image[y0:y1, x0:x1]``).
    """

    def __init__(self, image):
        self.image = image

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.image.shape)

    def _region(self, rows: tuple[int, int], cols: tuple[int, int], size) -> tuple[MapSearcher | None, int, int]:
        """A searcher of the map region that placements ``rows × cols`` (half-open) of an h×w
        template cover, one placement more on every side for the sub-pixel fit; its origin."""
        h, w = size
        y0, x0 = max(rows[0] - 1, 0), max(cols[0] - 1, 0)
        y1 = min(rows[1] + 1 + h - 1, self.shape[0])
        x1 = min(cols[1] + 1 + w - 1, self.shape[1])
        if y1 - y0 < h or x1 - x0 < w:
            return None, y0, x0
        region = np.ascontiguousarray(self.image[y0:y1, x0:x1])
        if not np.any(region):
            return None, y0, x0
        return MapSearcher(region, levels=0), y0, x0

    def _rows_cols(self, window, size) -> tuple[tuple[int, int], tuple[int, int]]:
        """Half-open placement ranges of an inclusive ``(x0, y0, x1, y1)`` window, clipped to the map."""
        if window is None:
            raise UserError("tiled map: a search needs a window; whole-map searches go through the "
                            "map's place index (the method's locate)")
        x0, y0, x1, y1 = (float(v) for v in window)
        if not all(math.isfinite(v) for v in (x0, y0, x1, y1)) or x1 < x0 or y1 < y0:
            raise UserError(f"window={window!r}: need finite x0 ≤ x1 and y0 ≤ y1 (map pixels)")
        valid_rows, valid_cols = self.shape[0] - size[0] + 1, self.shape[1] - size[1] + 1
        return ((max(math.floor(y0), 0), min(math.ceil(y1) + 1, valid_rows)),
                (max(math.floor(x0), 0), min(math.ceil(x1) + 1, valid_cols)))

    @staticmethod
    def _local(window, x0: int, y0: int):
        """``(x0, y0, x1, y1)`` — or a list of them (``exclude``) — in the region's pixels."""
        if window is None:
            return None
        if np.ndim(window) == 2:
            return [TiledSearcher._local(box, x0, y0) for box in window]
        return (window[0] - x0, window[1] - y0, window[2] - x0, window[3] - y0)

    def locate(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
               exclusion_px: float | None = None, exclude=None) -> Peak:
        """:meth:`MapSearcher.locate` in ``window`` (required), every placement of it scored."""
        size = np.shape(template)
        rows, cols = self._rows_cols(window, size)
        if rows[1] <= rows[0] or cols[1] <= cols[0]:
            return Peak.none()
        searcher, y0, x0 = self._region(rows, cols, size)
        if searcher is None:
            return Peak.none()
        local = (cols[0] - x0, rows[0] - y0, cols[1] - 1 - x0, rows[1] - 1 - y0)
        peak = searcher.locate(template, window=local, coarse=False, candidates=candidates,
                               exclusion_px=exclusion_px, exclude=self._local(exclude, x0, y0))
        return peak.shifted(x0, y0) if peak.score > 0 else peak

    def locate_with_evidence(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
                             rivals: int = RIVALS) -> tuple[Peak, Evidence]:
        """:meth:`MapSearcher.locate_with_evidence` in ``window`` (required), on the region it covers."""
        size = np.shape(template)
        rows, cols = self._rows_cols(window, size)
        valid = (self.shape[0] - size[0] + 1, self.shape[1] - size[1] + 1)
        # the region holds the widened null of a small window too (methods.core.evidence.null_surface)
        searcher, y0, x0 = ((None, 0, 0) if rows[1] <= rows[0] or cols[1] <= cols[0]
                            else self._region(widened(rows, valid[0]), widened(cols, valid[1]), size))
        if searcher is None:
            return Peak.none(), Evidence(0.0, ((size[1] - 1) / 2.0, (size[0] - 1) / 2.0))
        local = (cols[0] - x0, rows[0] - y0, cols[1] - 1 - x0, rows[1] - 1 - y0)
        peak, evidence = searcher.locate_with_evidence(template, window=local, coarse=False, candidates=candidates,
                                                       rivals=rivals)
        if peak.score <= 0:
            return peak, evidence
        return peak.shifted(x0, y0), replace(evidence, place=(evidence.place[0] + x0, evidence.place[1] + y0),
                                             rival_places=evidence.rival_places + (x0, y0))

    def climb(self, template, place: Peak, *, window=None, stride: int = 1, steps: int = 4) -> Peak:
        """:meth:`MapSearcher.climb` on the region a climb of ``steps`` moves from ``place`` can reach."""
        h, w = (np.shape(template)[0] - 1) * stride + 1, (np.shape(template)[1] - 1) * stride + 1
        reach = steps + 2
        near = (place.ix - reach, place.iy - reach, place.ix + reach, place.iy + reach)
        if window is not None:
            near = (max(near[0], window[0]), max(near[1], window[1]), min(near[2], window[2]),
                    min(near[3], window[3]))
            if near[2] < near[0] or near[3] < near[1]:
                return Peak.none()
        rows, cols = self._rows_cols(near, (h, w))
        if rows[1] <= rows[0] or cols[1] <= cols[0]:
            return Peak.none()
        searcher, y0, x0 = self._region(rows, cols, (h, w))
        if searcher is None:
            return Peak.none()
        local = (cols[0] - x0, rows[0] - y0, cols[1] - 1 - x0, rows[1] - 1 - y0)
        peak = searcher.climb(template, place.shifted(-x0, -y0), window=local, stride=stride, steps=steps)
        return peak.shifted(x0, y0) if peak.score > 0 else peak

    def scores(self, template, *, window=None) -> np.ndarray:
        """:meth:`MapSearcher.scores` in ``window`` (required)."""
        size = np.shape(template)
        wx0, wy0, wx1, wy1 = (math.floor(window[0]), math.floor(window[1]),
                              math.ceil(window[2]), math.ceil(window[3])) if window is not None else (0,) * 4
        rows, cols = self._rows_cols(window, size)
        out = np.zeros((wy1 - wy0 + 1, wx1 - wx0 + 1), np.float32)
        if rows[1] <= rows[0] or cols[1] <= cols[0]:
            return out
        searcher, y0, x0 = self._region(rows, cols, size)
        if searcher is not None:
            block = searcher.scores(template, window=(cols[0] - x0, rows[0] - y0, cols[1] - 1 - x0,
                                                      rows[1] - 1 - y0))
            out[rows[0] - wy0:rows[1] - wy0, cols[0] - wx0:cols[1] - wx0] = block
        return out
