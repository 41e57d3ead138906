"""Full-resolution answers near coarse seeds: climbs on single scores, FFT boxes moved to the peak.

:class:`methods.core._search.MapSearcher` finds seeds on a coarse level and
refines them here, on the full-resolution :class:`~methods.core._levels.Level`:
by hill climbing on single scalar products where the features are smooth
(:func:`climb_seeds`, :func:`climb_template`), else in a batch of FFT boxes
(:func:`refine_boxes`), a box moving on while its best lies on its edge
(:func:`box_climb`). Every climb is :func:`methods.core._climb.climb`.
"""

from __future__ import annotations

import numpy as np

from ._climb import ScoreCache, climb
from ._levels import Level, Query
from ._peaks import Peak, peak_in, subpixel_peak
from ._scores import template_energy


def block_peak(full: Level, query: Query, rows, cols, exclusion: float) -> Peak:
    """Peak among placements ``rows × cols``, with one pixel of margin for the sub-pixel fit."""
    (y0, y1), (x0, x1) = rows, cols
    valid_rows, valid_cols = full.valid(query.shape)
    my0, mx0 = max(y0 - 1, 0), max(x0 - 1, 0)
    my1, mx1 = min(y1 + 1, valid_rows), min(x1 + 1, valid_cols)
    block = full.block_scores(query, (my0, my1), (mx0, mx1))
    if query.keep_surface and query.surface is None:   # an exhaustive search's own block
        query.surface = (block, 1, (my0, mx0))
    peak = peak_in(block, (y0 - my0, y1 - my0, x0 - mx0, x1 - mx0), exclusion_px=exclusion)
    return peak.shifted(x0, y0) if peak.score > 0 else peak


def box_climb(full: Level, query: Query, y: float, x: float, rows, cols, margin: int, exclusion: float,
              steps: int = 4) -> Peak:
    """Refine a coarse guess in a (2·margin+1)² box inside ``rows × cols``.

    The box moves to the maximum while that lies on a border the window
    lets it cross, so a guess a few pixels off still climbs to the peak.
    """
    found = [Peak.none()]   # the last box's peak

    def box_peak(centre):
        cy, cx = centre
        box_rows = (max(cy - margin, rows[0]), min(cy + margin + 1, rows[1]))
        box_cols = (max(cx - margin, cols[0]), min(cx + margin + 1, cols[1]))
        if box_rows[1] <= box_rows[0] or box_cols[1] <= box_cols[0]:
            return None
        peak = found[0] = block_peak(full, query, box_rows, box_cols, exclusion)
        at_edge = ((peak.iy == box_rows[0] > rows[0]) or (peak.iy == box_rows[1] - 1 < rows[1] - 1)
                   or (peak.ix == box_cols[0] > cols[0]) or (peak.ix == box_cols[1] - 1 < cols[1] - 1))
        return (peak.iy, peak.ix) if peak.score > 0 and at_edge else None

    climb((int(round(y)), int(round(x))), box_peak, moves=steps)
    return found[0]


def climb_seeds(full: Level, query: Query, seeds: np.ndarray, factor: int, rows, cols) -> list[Peak]:
    """Full-resolution peak near each seed by hill climbing on single scores (smooth features).

    ``seeds`` are (row, column) placements ``factor`` times coarser. From the
    placement nearest a seed, move to the best of its 3 × 3 neighbourhood
    (inside the window) until the centre is best, at most as far as a
    refinement box would reach. Each score is one scalar product, far
    cheaper than the FFT of a box of a large template. ``second`` is left 0
    (no box to look for other peaks in).
    """
    valid_rows, valid_cols = full.valid(query.shape)
    cache = ScoreCache(lambda places: full.point_scores(query, np.array(places)).tolist())
    known = cache.known

    def uphill(centre):
        cy, cx = centre
        ring = [(y, x) for y in range(max(cy - 1, rows[0]), min(cy + 2, rows[1]))
                for x in range(max(cx - 1, cols[0]), min(cx + 2, cols[1]))]
        return cache.best(ring, centre)

    peaks = []
    for sy, sx in factor * seeds:
        start = (min(max(int(round(sy)), rows[0]), rows[1] - 1), min(max(int(round(sx)), cols[0]), cols[1] - 1))
        cy, cx = climb(start, uphill, moves=factor + 2)
        # The sub-pixel fit uses the neighbours the map has (outside the window too), as a box would.
        ys = [y for y in (cy - 1, cy, cy + 1) if 0 <= y < valid_rows]
        xs = [x for x in (cx - 1, cx, cx + 1) if 0 <= x < valid_cols]
        cache.add([(y, cx) for y in ys] + [(cy, x) for x in xs])
        grid = np.zeros((len(ys), len(xs)), np.float32)
        for i, y in enumerate(ys):
            grid[i, xs.index(cx)] = known[(y, cx)]
        for j, x in enumerate(xs):
            grid[ys.index(cy), j] = known[(cy, x)]
        best = known[(cy, cx)]
        if best <= 0.0:
            peaks.append(Peak.none())
            continue
        x, y = subpixel_peak(grid, ys.index(cy), xs.index(cx))
        peaks.append(Peak(x - xs.index(cx) + cx, y - ys.index(cy) + cy, best, 0.0, cx, cy))
    return peaks


def refine_boxes(full: Level, query: Query, seeds: np.ndarray, factor: int, rows, cols, exclusion: float,
                 bar: float = 0.0) -> list[Peak]:
    """Full-resolution peak of a box around each seed (``factor`` times coarser), all boxes in one FFT batch.

    A box whose best placement lies on an edge the window lets it cross
    climbs on (:func:`box_climb`), so a seed a few pixels off still finds its
    peak. Boxes whose best stays below ``bar`` cannot hold the answer:
    they give only their score and place (no climb, no sub-pixel fit).
    """
    margin = factor + 2
    boxes = full.boxes(query, np.rint(factor * seeds).astype(np.intp), margin, rows, cols)
    top_rows, top_cols, top_scores = boxes.maxima()
    refined = []
    for k in range(len(seeds)):
        iy, ix, score = int(top_rows[k]), int(top_cols[k]), float(top_scores[k])
        if score <= 0.0:
            refined.append(Peak.none())
            continue
        if score < bar:
            refined.append(Peak(float(ix), float(iy), score, 0.0, ix, iy))
            continue
        (oy, ox), (y0, y1, x0, x1) = boxes.origins[k], boxes.inner[k]
        at_edge = ((iy == oy + y0 > rows[0]) or (iy == oy + y1 - 1 < rows[1] - 1)
                   or (ix == ox + x0 > cols[0]) or (ix == ox + x1 - 1 < cols[1] - 1))
        refined.append(box_climb(full, query, iy, ix, rows, cols, margin, exclusion) if at_edge
                       else boxes.peak(k, exclusion))
    return refined


def climb_template(image: np.ndarray, template: np.ndarray, place: Peak, rows, cols, *, stride: int = 1,
                   steps: int = 4) -> Peak:
    """:meth:`methods.core._search.MapSearcher.climb` on the map feature ``image``: ``rows × cols``
    (half-open) are the placements the answer must stay in, ``template`` is already checked."""
    h, w = (template.shape[0] - 1) * stride + 1, (template.shape[1] - 1) * stride + 1   # the map area it spans
    energy = template_energy(template)
    flat = template.ravel()
    valid_rows, valid_cols = image.shape[0] - h + 1, image.shape[1] - w + 1

    def score_many(places) -> list[float]:   # one scalar product per place, no Python loop over pixels
        stack = np.stack([image[y:y + h:stride, x:x + w:stride] for y, x in places]).reshape(len(places), -1)
        corr = np.abs(np.vecdot(flat, stack))
        norms = np.sqrt(energy * np.vecdot(stack, stack).real.astype(np.float64))
        return np.divide(corr, norms, out=np.zeros(len(places)), where=norms > 0).tolist()

    cache = ScoreCache(score_many)

    def in_map(places):
        return [(y, x) for y, x in places if 0 <= y < valid_rows and 0 <= x < valid_cols]

    def cross(centre):
        y, x = centre
        return [(y, x), (y - 1, x), (y + 1, x), (y, x - 1), (y, x + 1)]

    def uphill(centre):
        cache.add(in_map(cross(centre)))
        inside = [p for p in cross(centre) if rows[0] <= p[0] < rows[1] and cols[0] <= p[1] < cols[1]]
        return cache.best(inside, centre)

    start = (min(max(int(place.iy), rows[0]), rows[1] - 1), min(max(int(place.ix), cols[0]), cols[1] - 1))
    cy, cx = climb(start, uphill, moves=steps)
    cache.add(in_map(cross((cy, cx))))
    best = cache[(cy, cx)]
    if best <= 0.0:
        return Peak.none()

    def offset(before, after) -> float:   # parabola along one axis, through the map's neighbours
        if len(in_map([before, after])) < 2:
            return 0.0
        return subpixel_peak(np.array([[cache[before], best, cache[after]]], np.float32), 0, 1)[0] - 1.0

    return Peak(cx + offset((cy, cx - 1), (cy, cx + 1)), cy + offset((cy - 1, cx), (cy + 1, cx)),
                min(best, 1.0), 0.0, cx, cy)
