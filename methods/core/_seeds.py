"""The coarse stages of :class:`methods.core._search.MapSearcher`'s global search: seeds for the refinement.

:func:`level_seeds` takes the best peaks of the map reduced ``levels`` times;
:func:`verified_seeds` takes them from the candidate level one halving
coarser, verified at ``levels``, when that level can decide
(:func:`ranks_its_crops` tells, once per map).
"""

from __future__ import annotations

import math

import numpy as np

from ._levels import Level, Query, level_range
from ._peaks import distinct_peaks, subpixel_peak
from ._pyramid import MIN_COARSE_SIDE, off_grid_crops, reduce

#: A coarse level hands this many times ``candidates`` peaks to the level below (each of its
#: placements stands for 2 × 2 placements there); the bound decides how many of them are examined.
SEEDS_PER_CANDIDATE = 4


def level_seeds(searcher, query: Query, rows, cols, count: int, exclusion: float):
    """Sub-pixel ``(y, x)`` placements at ``levels`` of the best ``SEEDS_PER_CANDIDATE × count``
    coarse peaks in the window, and their scores (best first); None when the window holds no
    coarse placement. :meth:`MapSearcher._refine` examines them while they could still win."""
    factor = 2 ** searcher.levels
    small = query.reduced(searcher.levels)
    valid_rows, valid_cols = searcher._coarse.valid(small.shape)
    crows, ccols = level_range(rows, factor, valid_rows), level_range(cols, factor, valid_cols)
    if crows[1] <= crows[0] or ccols[1] <= ccols[0]:
        return None
    surface = searcher._coarse.window_scores(small, crows, ccols)
    if query.keep_surface:
        query.surface = (surface, factor, (crows[0], ccols[0]))
    places, values = distinct_peaks(surface, SEEDS_PER_CANDIDATE * count, max(2, math.ceil(exclusion / factor)))
    if len(places) == 0:
        return None
    seeds = np.array([subpixel_peak(surface, iy, ix)[::-1] for iy, ix in places]) + (crows[0], ccols[0])
    return seeds, values

def verified_seeds(searcher, query: Query, rows, cols, count: int, exclusion: float):
    """Seeds at ``levels`` (as :func:`level_seeds`) from the candidate level one halving coarser,
    or None to start at ``levels``.

    The best ``SEEDS_PER_CANDIDATE × count`` peaks of the candidate level
    are scored at ``levels`` in small boxes. Reducing a template sharpens
    nothing: a place scores at a finer level at most about its coarse score
    divided by the phase robustness ρ of the candidate level (a true match
    cut off the coarse grid loses a factor ρ there). So when the best
    verified score is at least the first unverified peak's score / ρ, no
    peak left out could have won, and the verified best ``count`` are the
    seeds. Otherwise (flat coarse surfaces: features that differ between
    query and map at low frequencies, such as gray values under other
    light) the candidate level cannot decide, and the search starts at
    ``levels`` as if it did not exist.
    """
    upper = searcher._seed_level
    factor = 2 ** (searcher.levels + 1)
    if upper is None or min(query.shape) < MIN_COARSE_SIDE * factor:
        return None
    small = query.reduced(searcher.levels + 1)
    valid_rows, valid_cols = upper.valid(small.shape)
    srows, scols = level_range(rows, factor, valid_rows), level_range(cols, factor, valid_cols)
    if srows[1] <= srows[0] or scols[1] <= scols[0]:
        return None
    surface = upper.window_scores(small, srows, scols)
    wanted = SEEDS_PER_CANDIDATE * count
    places, values = distinct_peaks(surface, wanted + 1, max(2, math.ceil(exclusion / factor)))
    if len(places) == 0:
        return None
    middle = query.reduced(searcher.levels)
    valid_rows, valid_cols = searcher._coarse.valid(middle.shape)
    lrows = level_range(rows, factor // 2, valid_rows)
    lcols = level_range(cols, factor // 2, valid_cols)
    if lrows[1] <= lrows[0] or lcols[1] <= lcols[0]:
        return None
    # Verify best first, ``count`` at a time, until no unverified peak could win.
    found: list[tuple[float, int, int, float, float]] = []   # (score, row, column, y, x) at ``levels``
    for start in range(0, min(wanted, len(places)), count):
        coarse = np.array([subpixel_peak(surface, iy, ix)[::-1] for iy, ix in places[start:start + count]])
        centres = np.rint(2.0 * (coarse + (srows[0], scols[0]))).astype(np.intp)
        boxes = searcher._coarse.boxes(middle, centres, 2 + 2, lrows, lcols)
        iy, ix, scores = boxes.maxima()
        found += [(float(scores[k]), int(iy[k]), int(ix[k]), *boxes.subpixel(k, iy[k], ix[k]))
                  for k in range(len(scores)) if scores[k] > 0]
        following = start + count
        bound = float(values[following]) if following < len(values) else 0.0
        if found and bound <= searcher._seed_robustness * max(f[0] for f in found):
            break
    else:
        return None
    radius = max(2, math.ceil(exclusion / (factor // 2)))
    chosen: list[tuple[float, int, int, float, float]] = []
    for item in sorted(found, key=lambda f: -f[0]):
        if all(max(abs(item[1] - c[1]), abs(item[2] - c[2])) > radius for c in chosen):
            chosen.append(item)
            if len(chosen) == count:
                break
    return np.array([(c[3], c[4]) for c in chosen]), np.array([c[0] for c in chosen])


def ranks_its_crops(image: np.ndarray, level: Level, levels: int, samples: int = 8) -> bool:
    """Whether a search at ``levels`` finds map crops cut off its grid among its best few peaks.

    The crops of :func:`phase_robustness` are searched over the reduced
    map ``level``; each must be among its :data:`SEEDS_PER_CANDIDATE` best
    distinct peaks. Features whose reduced image stops telling places
    apart (the angle image, whose averages mean little where the angle
    wraps) fail, and the candidate level is not used.
    """
    crops = off_grid_crops(image, levels, samples, seed=0)
    if crops is None:
        return False
    for i, j, crop in crops:
        query = Query(reduce(crop, levels))
        if query.energy <= 0.0:
            continue
        places, _ = distinct_peaks(level.scores(query), SEEDS_PER_CANDIDATE, 2)
        if not any(i <= py <= i + 1 and j <= px <= j + 1 for py, px in places):
            return False
    return True
