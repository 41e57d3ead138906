"""A hypothesis's tracking window: one small correlation of the on-map part of its crop.

The tracker already knows where a hypothesis is to a few pixels and how it
is turned (the crop is resampled along the map's axes by its yaw,
:func:`methods.tracking._bank.turned_crop`). What a window must answer is
therefore small: the best placement among the few hundred around the
prediction, its residual turn, and its score. For a method whose features'
phase is the orientation (``i20_ratio``) that is one exhaustive correlation
in the window (:meth:`MapSearcher.locate`), the yaw from the phase of the
match (:func:`methods.locate._yaw.tensor_yaw`) and, when that turn is more
than :data:`MIN_CLIMB_TURN`, a climb of the features turned back by it; no turned fallback searches (the yaw is known), no
whole-map decision (a window is not a uniqueness test: the bank's own
confirmation decides, :meth:`HypothesisTracker._confirms`). Other methods
go through their own ``locate(near=…, radius_px=…)``.

Near the map's edge the crop is cut to the rectangle of it that lies on the
mapped floor at every placement of the window (:func:`mapped_part`: inside the
map and off the mosaic's empty border), and searched
alone: the part of the picture past the edge shows floor the map does not
hold and would only lower (or, where the floor repeats, fake) the score.
When less than :data:`MIN_ON_MAP_SHARE` of the crop is left, the window is
not searched and the hypothesis coasts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .. import Estimate, GroundMap, Method
from .._estimate import margin_confidence
from ..core._window import window_edge
from ..locate._yaw import SAMPLE_STRIDE, tensor_yaw, turn_features
from ..plugins._feature_method import search_window

#: A window is searched only when at least this share of the crop lies on the map at every placement
#: of it, and the part left is at least :data:`MIN_ON_MAP_SIDE_PX` a side (below that a part of the
#: floor too small to tell a place from its neighbours' is all there is to match).
MIN_ON_MAP_SHARE = 0.4
MIN_ON_MAP_SIDE_PX = 48
#: The residual turn read from the phase is clipped to this (the crop is turned by the prediction,
#: good to a degree or two; more is a wrong place's phase).
MAX_RESIDUAL_TURN = math.radians(5.0)
#: Below this residual turn the correlation's sub-pixel peak is the place: the climb at the turn moves
#: it by less than its own scatter (0.27-0.29 px median either way at 0.1-0.25 degrees on the default
#: drive; 0.26 against 0.29 px at 0.5 degrees), and a tracked hypothesis's turn is mostly this small.
MIN_CLIMB_TURN = math.radians(0.3)


@dataclass(frozen=True)
class Part:
    """The rectangle of a crop searched: rows ``r0:r1``, columns ``c0:c1`` of the crop."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def shape(self) -> tuple[int, int]:
        return self.r1 - self.r0, self.c1 - self.c0

    def centre_offset(self, crop_shape: tuple[int, int]) -> tuple[float, float]:
        """(dx, dy) from the crop's centre to the part's centre, px."""
        h, w = crop_shape
        return (self.c0 + self.c1 - 1) / 2.0 - (w - 1) / 2.0, (self.r0 + self.r1 - 1) / 2.0 - (h - 1) / 2.0

    def share(self, crop_shape: tuple[int, int]) -> float:
        h, w = self.shape
        return h * w / float(crop_shape[0] * crop_shape[1])


def _span(start: float, size: int, radius: float, limit: int) -> tuple[int, int]:
    """Indices ``[a, b)`` of a crop axis whose pixels lie in ``[0, limit)`` however the crop, starting at
    ``start``, moves by up to ``radius``."""
    a = max(0, math.ceil(radius - start))
    b = min(size, math.floor(limit - 1 - radius - start) + 1)
    return a, max(a, b)


def on_map_part(map_shape: tuple[int, int], crop_shape: tuple[int, int], near: tuple[float, float],
                radius: float) -> Part:
    """The part of a crop centred at ``near`` (map px, crop along the map's axes) that lies on the map
    at every placement within ``radius`` of it: the whole crop away from the map's edge."""
    (big_h, big_w), (h, w) = map_shape, crop_shape
    left, top = near[0] - (w - 1) / 2.0, near[1] - (h - 1) / 2.0
    c0, c1 = _span(left, w, radius + 1.0, big_w)
    r0, r1 = _span(top, h, radius + 1.0, big_h)
    return Part(r0, r1, c0, c1)


def unmapped_table(gmap: GroundMap) -> np.ndarray:
    """Summed-area table (``cv2.integral``, cached on the map) of the map's unmapped pixels: those no
    survey frame covered, whose mosaiced features are exactly 0 (the band along a mosaic's ragged border,
    inside its bounding rectangle)."""
    key = "unmapped_table"
    if key not in gmap.cache:
        gmap.cache[key] = cv2.integral(np.ascontiguousarray(gmap.features == 0, dtype=np.uint8))
    return gmap.cache[key]


def mapped_part(gmap: GroundMap, crop_shape: tuple[int, int], near: tuple[float, float], radius: float) -> Part:
    """:func:`on_map_part`, cut further until no placement of it within ``radius`` covers an unmapped
    pixel (:func:`unmapped_table`): the side whose outermost line covers the most of them goes first.

    Matching floor the map does not hold against the mosaic's empty border would only lower the true
    place's score and pull the best placement towards the mapped floor (4-7 px on a laminate drive
    leaving the map, then misses instead of coasting).
    """
    part = on_map_part(gmap.shape, crop_shape, near, radius)
    if gmap.is_tiled():
        return part
    table = unmapped_table(gmap)
    (h, w), reach = crop_shape, radius + 1.0
    x0, y0 = near[0] - (w - 1) / 2.0, near[1] - (h - 1) / 2.0

    def unmapped(r0: int, r1: int, c0: int, c1: int) -> int:
        """Unmapped pixels under rows r0:r1, columns c0:c1 of the crop at any placement."""
        ya, yb = max(0, math.floor(y0 + r0 - reach)), min(gmap.shape[0], math.ceil(y0 + r1 - 1 + reach) + 1)
        xa, xb = max(0, math.floor(x0 + c0 - reach)), min(gmap.shape[1], math.ceil(x0 + c1 - 1 + reach) + 1)
        if yb <= ya or xb <= xa:
            return 0
        return int(table[yb, xb] - table[ya, xb] - table[yb, xa] + table[ya, xa])

    r0, r1, c0, c1 = part.r0, part.r1, part.c0, part.c1
    while r1 > r0 and c1 > c0 and unmapped(r0, r1, c0, c1) > 0 and enough_on_map(Part(r0, r1, c0, c1), crop_shape):
        sides = (unmapped(r0, r0 + 1, c0, c1), unmapped(r1 - 1, r1, c0, c1),
                 unmapped(r0, r1, c0, c0 + 1), unmapped(r0, r1, c1 - 1, c1))
        side = int(np.argmax(sides))
        r0, r1 = r0 + (side == 0), r1 - (side == 1)
        c0, c1 = c0 + (side == 2), c1 - (side == 3)
    return Part(r0, r1, c0, c1)


def enough_on_map(part: Part, crop_shape: tuple[int, int]) -> bool:
    """Whether the part left of a crop is enough to decide on (:data:`MIN_ON_MAP_SHARE`)."""
    return part.share(crop_shape) >= MIN_ON_MAP_SHARE and min(part.shape) >= MIN_ON_MAP_SIDE_PX


def window_match(method: Method, gmap: GroundMap, crop: np.ndarray, near: tuple[float, float], radius: float,
                 part: Part | None = None) -> Estimate:
    """The best place of ``crop`` (float32 gray, along the map's axes) within ``radius`` of ``near``.

    Parameters
    ----------
    method, gmap
        The method and its map.
    crop : ndarray
        The hypothesis's turned crop.
    near : (float, float)
        Predicted map position of the crop's centre.
    radius : float
        Window half-size, px.
    part : Part, optional
        The part of the crop to search (default all of it); the answer is the crop centre's place.

    Returns
    -------
    Estimate
        Position of the crop's centre, residual yaw, score and confidence
        (``1 − second/best`` within the window); verdict ``window_edge`` when
        the best placement lies on the window's edge, else ``not_found``
        (a window decides nothing about the whole map). Methods without the
        fast path give their own windowed locate.
    """
    if part is None:
        part = Part(0, crop.shape[0], 0, crop.shape[1])
    dx, dy = part.centre_offset(crop.shape)
    piece = np.ascontiguousarray(crop[part.r0:part.r1, part.c0:part.c1])
    centre = (near[0] + dx, near[1] + dy)
    if method.phase_window_search(gmap):
        found = _phase_window(method, gmap, piece, centre, radius)
    else:
        found = method.locate(gmap, piece, near=centre, radius_px=radius)
    if found.score <= 0.0:
        return found
    return Estimate(found.x_px - dx, found.y_px - dy, found.yaw, found.score, found.confidence,
                    verdict=found.verdict, reason=found.reason, chance=found.chance)


def _phase_window(method: Method, gmap: GroundMap, gray: np.ndarray, near, radius) -> Estimate:
    """One exhaustive correlation in the window, the yaw from the match's phase, a climb at that yaw."""
    window = search_window(gmap.shape, gray.shape, near, radius)
    if window is None:
        return Estimate.not_located(reason="the search window holds no placement of the query")
    searcher = method.searcher(gmap)
    template = method.features(gray)
    peak = searcher.locate(template, window=window, coarse=False)
    if peak.score <= 0.0:
        return Estimate.not_located(reason="no placement of the query scores above 0")
    h, w = gray.shape
    if window_edge((peak.ix, peak.iy), window, limits=(gmap.shape[1] - w, gmap.shape[0] - h)):
        return Estimate(peak.x + (w - 1) / 2.0, peak.y + (h - 1) / 2.0, 0.0, float(peak.score), 0.0,
                        verdict="window_edge", reason="the best placement lies on the window's edge", chance=1.0)
    turn = min(max(tensor_yaw(template, searcher.image, peak, stride=SAMPLE_STRIDE), -MAX_RESIDUAL_TURN),
               MAX_RESIDUAL_TURN)
    x, y = (peak.x, peak.y) if abs(turn) < MIN_CLIMB_TURN else _climbed(searcher, template, peak, window, turn)
    return Estimate(x + (w - 1) / 2.0, y + (h - 1) / 2.0, turn, float(peak.score),
                    margin_confidence(peak.score, peak.second),
                    verdict="not_found", reason="a tracking window: confirmed by the tracker, not the located rule",
                    chance=1.0)


def _climbed(searcher, template: np.ndarray, peak, window, turn: float) -> tuple[float, float]:
    """The placement of ``template`` turned back by ``turn``, climbed from ``peak`` (the peak's own
    when the climb finds nothing)."""
    h, w = template.shape
    margin = max(0, min(int(math.ceil(0.5 * max(h, w) * abs(turn))) + 1, (min(h, w) - 8) // 2))
    turned = turn_features(template, turn, margin=margin, stride=SAMPLE_STRIDE)
    inner = tuple(v + margin for v in window)
    climbed = searcher.climb(turned, peak.shifted(margin, margin), window=inner, stride=SAMPLE_STRIDE)
    return (climbed.x - margin, climbed.y - margin) if climbed.score > 0.0 else (peak.x, peak.y)
