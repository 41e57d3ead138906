"""The map's coarse levels: halving it, and self-tests of how far its features survive halving.

A coarse-to-fine search is only as good as its coarse level: smooth features
(I20, normalized gray) keep a crop's match through a halving or two, sharp
ones (LoG-enhanced gray) lose it to the sampling phase. These tests run on
the map itself, so :class:`methods.core._search.MapSearcher` decides per map.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ._scores import template_energy

#: Coarse search needs templates at least this many coarse pixels on each side; else full search.
MIN_COARSE_SIDE = 8


#: The most the automatic choice of ``levels`` reduces the map (2 → 4× smaller).
AUTO_LEVELS = 2


#: A coarse level is used automatically only if crops cut at the worst sampling phase still score
#: at least this much against the reduced map at their place (see :func:`phase_robustness`).
MIN_PHASE_ROBUSTNESS = 0.8


def reduce(image: np.ndarray, levels: int) -> np.ndarray:
    """Halve an image ``levels`` times with ``cv2.pyrDown`` (complex: real and imaginary parts as two channels).

    Pixel (i, j) of the result is centred on pixel (2**levels·i, 2**levels·j)
    of the input, for maps and templates alike, so a coarse placement times
    2**levels is a full-resolution placement.
    """
    if levels == 0:
        return image
    complex_ = image.dtype.kind == "c"
    if complex_:   # real and imaginary parts as the two channels of one float32 image, no copy
        image = np.ascontiguousarray(image, np.complex64).view(np.float32).reshape(*image.shape, 2)
    for _ in range(levels):
        image = cv2.pyrDown(image)
    return image.view(np.complex64)[..., 0] if complex_ else image


def off_grid_crops(image: np.ndarray, levels: int, samples: int, seed: int):
    """Seeded map crops cut half a coarse pixel off the grid of ``levels``: ``(i, j, crop)``.

    The crop's top-left lies between coarse placements (i, j) and (i + 1, j + 1),
    the worst sampling phase for a search at ``levels``. None if the map is too small.
    """
    factor = 2 ** levels
    big_h, big_w = image.shape
    h, w = (min(n // 3, side) // factor * factor for n, side in zip(image.shape, (128, 160)))
    if min(h, w) < MIN_COARSE_SIDE * factor:
        return None
    rng = np.random.default_rng(seed)
    crops = []
    for _ in range(samples):
        i = int(rng.integers(0, (big_h - h) // factor))
        j = int(rng.integers(0, (big_w - w) // factor))
        y, x = i * factor + factor // 2, j * factor + factor // 2
        crops.append((i, j, np.ascontiguousarray(image[y:y + h, x:x + w])))
    return crops


def phase_robustness(image: np.ndarray, levels: int, *, samples: int = 8, seed: int = 0,
                     coarse: np.ndarray | None = None) -> float:
    """How well a coarse search at ``levels`` can see a template that does not sit on the coarse grid.

    Crops of the map cut half a coarse pixel off the grid are reduced like a
    query and scored (Schwartz) against the reduced map at their place. Smooth
    features (I20, gray) keep scores near 1; sharp ones (LoG-enhanced gray)
    lose most of their energy to the sampling phase, and a coarse search
    would then miss the true place.

    ``coarse``, if given, is ``reduce(image, levels)`` already computed.

    Returns
    -------
    float
        Mean score over the crops with energy; 0 if the map is too small or
        empty for the test.
    """
    crops = off_grid_crops(image, levels, samples, seed)
    if crops is None:
        return 0.0
    coarse = reduce(image, levels) if coarse is None else coarse
    scores = []
    for i, j, crop in crops:
        small = reduce(crop, levels)
        energy = template_energy(small)
        if energy <= 0.0:
            continue
        best = 0.0
        for cy in (i, i + 1):
            for cx in (j, j + 1):
                window = coarse[cy:cy + small.shape[0], cx:cx + small.shape[1]]
                if window.shape == small.shape and template_energy(window) > 0.0:
                    cosine = abs(np.vdot(small, window)) / math.sqrt(energy * template_energy(window))
                    best = max(best, float(cosine))
        scores.append(best)
    return float(np.mean(scores)) if scores else 0.0


def auto_levels(image: np.ndarray) -> int:
    """The most reduction (≤ :data:`AUTO_LEVELS`) whose :func:`phase_robustness` is good enough; 0 if none."""
    for levels in range(AUTO_LEVELS, 0, -1):
        if phase_robustness(image, levels) >= MIN_PHASE_ROBUSTNESS:
            return levels
    return 0


def shift_robustness(image: np.ndarray, shift: int, *, samples: int = 8, seed: int = 0) -> float:
    """How much of a match's score contrast survives a shift of ``shift`` px (diagonally), in [0, 1].

    Map crops are scored against the map ``shift`` pixels off and against
    unrelated places; the result is ``(shifted − unrelated) / (1 − unrelated)``,
    so a large constant part of the features (gray values) that makes every
    placement score high does not pass for smoothness. Near 1: the score
    surface rises steadily to a true peak over that distance, and a climb from
    a seed that far off reaches the top. Sharp features (LoG-enhanced gray)
    fall to a fraction a pixel away, between side lobes a climb could end on.
    0 if the map is too small for the test.
    """
    big_h, big_w = image.shape
    h, w = (min(n // 3, side) for n, side in zip(image.shape, (128, 160)))
    if min(h, w) < MIN_COARSE_SIDE or big_h < h + shift + 1 or big_w < w + shift + 1:
        return 0.0
    rng = np.random.default_rng(seed)

    def cosine(a: np.ndarray, b: np.ndarray) -> float | None:
        energy = template_energy(a) * template_energy(b)
        return abs(np.vdot(a, np.ascontiguousarray(b))) / math.sqrt(energy) if energy > 0.0 else None

    shifted, unrelated = [], []
    for _ in range(samples):
        y, x = int(rng.integers(0, big_h - h - shift)), int(rng.integers(0, big_w - w - shift))
        far_y, far_x = int(rng.integers(0, big_h - h)), int(rng.integers(0, big_w - w))
        crop = np.ascontiguousarray(image[y:y + h, x:x + w])
        near = cosine(crop, image[y + shift:y + h + shift, x + shift:x + w + shift])
        far = cosine(crop, image[far_y:far_y + h, far_x:far_x + w])
        if near is not None and far is not None:
            shifted.append(near)
            unrelated.append(far)
    if not shifted or np.mean(unrelated) >= 1.0:
        return 0.0
    return float((np.mean(shifted) - np.mean(unrelated)) / (1.0 - np.mean(unrelated)))
