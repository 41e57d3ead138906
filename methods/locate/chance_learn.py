"""Learn a map's chance model (:mod:`methods.locate.chance_model`) when the map is built.

Two samples, both from what the map was made of, none from queries:

* *Chance* (:func:`chance_tail_of_size`): patches of the map, of a query's
  size, each searched over a block of the map with every placement that
  overlaps the patch's own place left out. Their peaks (local maxima
  :data:`PEAK_SPACING_PX` apart) are what the map offers a query by chance,
  with the floor's symmetries and partial repeats in it; peaks that score
  like a true match are exact copies, marked apart, not chance. Scores are
  measured in units of the patch's own chance scale; each patch's upper
  tail gives a level, a scale and a rate per placement (:func:`patch_tail`),
  and the model's rate is their mean: a mixture over the floor's patches.
* *True matches* (:func:`true_scores`): patches of a survey frame, with the
  features a query gets (computed on the patch alone), scored against
  another survey frame that saw the same floor (the map's placements say
  where), best within :data:`TRUE_SEARCH_PX`; at full resolution and reduced
  1–3 times, as the searches rank places.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from groundmap.methods.core.evidence import chance_scale, chance_z, power_grid
from groundmap.methods.core.peaks import distinct_peaks
from groundmap.methods.core.pyramid import reduce
from groundmap.methods.core.scores import schwartz_scores
from groundmap.methods.mosaic.compose import frame_transform

from .chance_model import PEAKS_ABOVE, TRUE_SPREAD, ChanceModel

#: Query sizes learned, as fractions of the survey frame's sides.
SIDE_FRACTIONS = (0.125, 0.25, 0.5, 1.0)
#: Smallest side (px) of a learned size.
MIN_SIDE = 24
#: Side (placements) of the block of the map each patch is searched in.
BLOCK = 256
#: Chance peaks are local maxima this far apart (px): about the features' correlation length.
PEAK_SPACING_PX = 8
#: Peaks taken from each block (the pooled tail uses the upper ones).
BLOCK_PEAKS = 32
#: Survey frame pairs per size for the true-match sample.
PAIRS = 32
#: A true match is the best score within this many px of where the map places it.
TRUE_SEARCH_PX = 4
#: Pyramid levels of the true-match sample (0 = full resolution).
LEVELS = 4
#: Most turn (radians) between two survey frames paired for the true-match sample.
PAIR_TURN = math.radians(1.0)


def query_sizes(frame_size, map_shape) -> list[tuple[int, int]]:
    """The sizes learned: :data:`SIDE_FRACTIONS` of the frame, at least :data:`MIN_SIDE`, inside the map."""
    fh, fw = frame_size
    sizes = {(max(MIN_SIDE, round(fh * f)), max(MIN_SIDE, round(fw * f))) for f in SIDE_FRACTIONS}
    return sorted((s for s in sizes if s[0] < map_shape[0] and s[1] < map_shape[1]), key=lambda s: s[0] * s[1])


def learn_model(features, grays: Sequence[np.ndarray], placements: np.ndarray, feature_fn: Callable,
                *, patches: int = 40, seed: int = 0) -> ChanceModel:
    """The chance model of the map with ``features``, made from survey frames ``grays`` (float32 gray)
    at ``placements`` (the map's) by ``feature_fn`` (the method's features); deterministic for ``seed``."""
    frame_size = tuple(grays[0].shape[:2])
    sizes = query_sizes(frame_size, features.shape)
    rng = np.random.default_rng(seed)
    pairs = overlapping_pairs(placements, frame_size)
    cache: dict = {}
    sizes = np.asarray(sizes, np.int64).reshape(-1, 2)
    true_z = np.stack([true_scores(grays, pairs, feature_fn, size, rng, cache) for size in sizes])
    places = {tuple(size): _energetic(features, tuple(size), rng, patches) for size in sizes}
    power = floor_power(features, places)
    known = ChanceModel(sizes, np.zeros((len(sizes), patches, 5)), true_z.reshape(len(sizes), PAIRS, LEVELS), power)
    tails = []
    for size in sizes:
        full = known.true_z(size)
        copy_level = float(np.quantile(full, TRUE_SPREAD[0])) if len(full) >= 4 else math.inf
        tail = chance_tail_of_size(features, tuple(size), places[tuple(size)], rng, copy_level, power)
        tails.append(np.vstack([tail, np.full((patches - len(tail), 5), np.nan)]))
    return ChanceModel(sizes, np.stack(tails), known.true_z_all, power)


def floor_power(features, places: dict) -> np.ndarray:
    """The mean power grid (:func:`methods.core.evidence.power_grid`) of the map patches at ``places``
    (``{size: [(row, col), ...]}``), each scaled to unit sum: the floor's spectrum, at any size."""
    grids = []
    for (h, w), tops in places.items():
        for y, x in tops:
            grid = power_grid(np.asarray(features[y:y + h, x:x + w]))
            if grid.sum() > 0:
                grids.append(grid / grid.sum())
    return np.mean(grids, axis=0) if grids else np.ones((32, 32))


def _energetic(features, size, rng, count: int) -> list[tuple[int, int]]:
    """``count`` random top-left placements of ``size`` whose window holds at least half the median
    energy of such windows (a mosaic's uncovered corners hold none)."""
    h, w = size
    rows, cols = features.shape[0] - h + 1, features.shape[1] - w + 1
    places = np.column_stack([rng.integers(0, rows, 4 * count), rng.integers(0, cols, 4 * count)])
    energy = np.array([float(np.sum(np.abs(np.asarray(features[y:y + h:4, x:x + w:4])) ** 2)) for y, x in places])
    keep = places[energy >= 0.5 * np.median(energy)] if np.any(energy > 0) else places[:0]
    return [tuple(map(int, p)) for p in keep[:count]]


def chance_tail_of_size(features, size, tops, rng, copy_level: float, power: np.ndarray) -> np.ndarray:
    """The chance tails of the map patches of ``size`` at ``tops`` (``ChanceModel.tails[size]``: one
    row per patch, NaN for a patch without room for peaks), scores in units of each patch's chance
    scale on the floor's ``power``. Peaks whose ``z`` reaches ``copy_level`` (a true match's low
    quantile) are exact copies, not chance (unless nearly every peak does: then chance scores like a
    true match, and they stay); partial copies stay in the tail they make heavier."""
    h, w = size
    rows, cols = features.shape[0] - h + 1, features.shape[1] - w + 1
    block = (min(BLOCK, rows), min(BLOCK, cols))
    out = np.full((len(tops), 5), np.nan)
    for k, (py, px) in enumerate(tops):
        template = np.asarray(features[py:py + h, px:px + w])
        scale = chance_scale(power_grid(template), power, h * w)
        by, bx = _block_away(py, px, size, block, (rows, cols), rng)
        region = np.asarray(features[by:by + block[0] + h - 1, bx:bx + block[1] + w - 1])
        surface = schwartz_scores(region, template)
        surface[max(py - h + 1 - by, 0):max(py + h - by, 0), max(px - w + 1 - bx, 0):max(px + w - bx, 0)] = 0.0
        _, values = distinct_peaks(surface, BLOCK_PEAKS, PEAK_SPACING_PX)
        z = chance_z(values)
        chance = z[z < copy_level]
        if len(chance) < PEAKS_ABOVE + 2:
            chance = z
        if scale <= 0.0 or len(chance) < PEAKS_ABOVE + 2:
            continue
        out[k] = (*patch_tail(chance / scale), np.count_nonzero(surface > 0), float(np.any(z >= copy_level)))
    return out


def patch_tail(t: np.ndarray) -> tuple[float, float, int]:
    """Level, scale and spacings of one patch's chance peaks ``t`` (best first): the level is the
    :data:`PEAKS_ABOVE`-th peak, the scale the mean normalized spacing ``i·(t_i − t_{i+1})`` of all
    ranks (exponential of that scale for an exponential tail; Rényi), the best ones included, so a
    partial copy among them makes the tail heavier."""
    ranks = np.arange(1, len(t))
    scale = float(np.mean(ranks * (t[:-1] - t[1:])))
    return float(t[PEAKS_ABOVE - 1]), max(scale, 1e-9), len(ranks)


def _block_away(py, px, size, block, valid, rng, tries: int = 4) -> tuple[int, int]:
    """Top-left of a ``block`` of placements, the one of ``tries`` random ones that overlaps the
    patch at ``(py, px)`` least."""
    h, w = size
    best, best_overlap = (0, 0), math.inf
    for _ in range(tries):
        by, bx = int(rng.integers(0, valid[0] - block[0] + 1)), int(rng.integers(0, valid[1] - block[1] + 1))
        oy = max(0, min(by + block[0], py + h) - max(by, py - h + 1))
        ox = max(0, min(bx + block[1], px + w) - max(bx, px - w + 1))
        if oy * ox < best_overlap:
            best, best_overlap = (by, bx), oy * ox
    return best


def overlapping_pairs(placements: np.ndarray, frame_size) -> list[tuple[int, int, float, float]]:
    """Pairs of survey frames ``(i, j, du, dv)`` at nearly one heading that overlap: frame j's pixel
    (0, 0) lies at frame i's pixel ``(du, dv)``."""
    fh, fw = frame_size
    found = []
    placed = [k for k in range(len(placements)) if np.all(np.isfinite(placements[k]))]
    for a, i in enumerate(placed):
        to_i = np.linalg.inv(np.vstack([frame_transform(placements[i], frame_size), [0, 0, 1]]))
        for j in placed[a + 1:]:
            turn = (placements[j, 2] - placements[i, 2] + math.pi) % (2 * math.pi) - math.pi
            if abs(turn) > PAIR_TURN:
                continue
            du, dv = (to_i @ np.vstack([frame_transform(placements[j], frame_size), [0, 0, 1]]))[:2, 2]
            if abs(du) < fw and abs(dv) < fh:
                found.append((i, j, float(du), float(dv)))
    return found


def true_scores(grays, pairs, feature_fn, size, rng, cache: dict) -> np.ndarray:
    """``z`` of :data:`PAIRS` true matches of ``size`` at levels ``0 … LEVELS−1`` (NaN rows: no pair fits)."""
    h, w = size
    fh, fw = grays[0].shape[:2]
    r = TRUE_SEARCH_PX
    out = np.full((PAIRS, LEVELS), np.nan)
    fits = [p for p in pairs if fw - abs(p[2]) >= w + 2 * r + 2 and fh - abs(p[3]) >= h + 2 * r + 2]
    if not fits:
        return out
    chosen = rng.choice(len(fits), size=min(PAIRS, len(fits)), replace=False)
    for row, k in enumerate(chosen):
        i, j, du, dv = fits[k]
        u0 = int(rng.integers(max(0, math.ceil(du)) + r, min(fw, math.floor(du) + fw) - w - r + 1))
        v0 = int(rng.integers(max(0, math.ceil(dv)) + r, min(fh, math.floor(dv) + fh) - h - r + 1))
        query = feature_fn(np.ascontiguousarray(grays[i][v0:v0 + h, u0:u0 + w]))
        if j not in cache:
            cache[j] = feature_fn(grays[j])
        x, y = u0 - du, v0 - dv   # the patch's top-left in frame j
        for level in range(LEVELS):
            f = 2 ** level
            small, other = reduce(query, level), _reduced(cache, j, level)
            pad = -(-r // f) + 1
            y0, x0 = max(int(math.floor(y / f)) - pad, 0), max(int(math.floor(x / f)) - pad, 0)
            region = other[y0:y0 + small.shape[0] + 2 * pad + 1, x0:x0 + small.shape[1] + 2 * pad + 1]
            if region.shape[0] >= small.shape[0] and region.shape[1] >= small.shape[1] and min(small.shape) >= 4:
                out[row, level] = float(chance_z([schwartz_scores(region, small).max()])[0])
    return out


def _reduced(cache: dict, j: int, level: int) -> np.ndarray:
    """Frame ``j``'s features halved ``level`` times (kept in ``cache``)."""
    key = (j, level)
    if key not in cache:
        cache[key] = cache[j] if level == 0 else reduce(_reduced(cache, j, level - 1), 1)
    return cache[key]
