"""Fast Schwartz-score search of one map for many templates (issue 6).

:class:`MapSearcher` keeps what every query reuses — the map and its
reductions, their spectra at fast FFT sizes, the integral images of their
energy, the window norms per template shape — and answers three kinds of
question:

* ``scores(t)``: the same surface as :func:`methods.core.scores.schwartz_scores`;
* ``locate(t)``: global search, coarse-to-fine by default. The template and
  the map are reduced (``cv2.pyrDown``, real and imaginary parts as two
  channels); the best peaks of a *candidate level* one halving below
  ``levels`` are verified at ``levels`` until no other peak could win, and
  the best seeds are refined at full resolution, by climbing on single
  scores (smooth features) or in batched FFT boxes. When the candidate level
  cannot decide, the search starts at ``levels``;
* ``locate(t, window=...)``: only the placements in a window, computed on the
  sub-image alone (tracking).

The thesis shrank its ~2000×2000 map to make the search bearable
(Section 4.4); coarse-to-fine keeps full resolution for the answer, which on
the benchmark is the exhaustive search's (docs/performance.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from groundmap.datasets.errors import UserError

from .features import as_feature
from .scores import (Peak, box_energies, check_template, correlate, energy_floor, energy_integral,
                         fft_shape, inverse_norms, local_maxima, normalize_scores, peak_in, spectrum,
                         subpixel_peak, template_energy, window_energy)

__all__ = ["MapSearcher", "auto_levels", "phase_robustness", "reduce", "shift_robustness"]

#: Coarse search needs templates at least this many coarse pixels on each side; else full search.
MIN_COARSE_SIDE = 8

#: The most the automatic choice of ``levels`` reduces the map (2 → 4× smaller).
AUTO_LEVELS = 2

#: A coarse level is used automatically only if crops cut at the worst sampling phase still score
#: at least this much against the reduced map at their place (see :func:`phase_robustness`).
MIN_PHASE_ROBUSTNESS = 0.8

#: The full-resolution answer climbs from its seed by single scalar products (no FFT box) when a
#: shift as large as a seed's error (half a coarse pixel) keeps at least this share of a match's
#: score contrast (:func:`shift_robustness`).
MIN_SHIFT_ROBUSTNESS = 0.9

#: The most halvings of the map: ``levels`` ≤ 4, so a candidate level exists for ``levels`` ≤ 3.
MAX_LEVELS = 4

#: A coarse level hands this many times ``candidates`` peaks to the level below (each of its
#: placements stands for 2 × 2 placements there); the bound decides how many of them are examined.
SEEDS_PER_CANDIDATE = 4

#: Windows with at most this many placements (radius ≤ 64 px) are searched exhaustively: one FFT
#: of the sub-image is then cheaper than the coarse level plus the refinement of its candidates.
EXHAUSTIVE_PLACEMENTS = 129 * 129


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


def _off_grid_crops(image: np.ndarray, levels: int, samples: int, seed: int):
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
    crops = _off_grid_crops(image, levels, samples, seed)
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


class _Query:
    """A template with what its searches reuse: energy, spectrum per FFT size, reduced versions."""

    def __init__(self, template: np.ndarray):
        self.template = template
        self.shape = template.shape
        self.real = template.dtype.kind == "f"
        self._energy: float | None = None
        self._spectra: dict[tuple[int, int], np.ndarray] = {}
        self._reduced: dict[int, _Query] = {}   # not {0: self}: a cycle would keep the spectra until a GC
        #: full-resolution placements (y0, y1, x0, x1), half-open, that this search must not answer
        #: (a null sample's true place); every level scores them 0
        self.banned: tuple[int, int, int, int] | None = None

    @property
    def energy(self) -> float:
        """``‖t‖²`` (computed when first needed: intermediate reductions never need it)."""
        if self._energy is None:
            self._energy = template_energy(self.template)
        return self._energy

    def spectrum(self, shape) -> np.ndarray:
        if shape not in self._spectra:
            self._spectra[shape] = spectrum(self.template, shape)
        return self._spectra[shape]

    def reduced(self, levels: int) -> "_Query":
        """The template halved ``levels`` times (each level from the one above it)."""
        if levels == 0:
            return self
        if levels not in self._reduced:
            self._reduced[levels] = _Query(reduce(self.reduced(levels - 1).template, 1))
            self._reduced[levels].banned = self.banned
        return self._reduced[levels]


class _Level:
    """One resolution of the map: spectrum, energy integral and window norms per template shape."""

    def __init__(self, image: np.ndarray, *, eager: bool, factor: int = 1):
        self.image = image
        self.factor = factor   # a placement here is the full-resolution placement times this
        self.integral = energy_integral(image)
        self.fft_shape = fft_shape(image.shape)
        self._spectrum = spectrum(image, self.fft_shape) if eager else None
        self._norms: dict[tuple[int, int], np.ndarray] = {}

    @property
    def spectrum(self) -> np.ndarray:
        if self._spectrum is None:
            self._spectrum = spectrum(self.image, self.fft_shape)
        return self._spectrum

    def valid(self, size) -> tuple[int, int]:
        """Number of valid placements (rows, columns) of an h×w template."""
        return self.image.shape[0] - size[0] + 1, self.image.shape[1] - size[1] + 1

    def norms(self, size) -> np.ndarray:
        size = tuple(size)
        if size not in self._norms:
            self._norms[size] = inverse_norms(window_energy(self.integral, size),
                                              energy_floor(self.integral, size))
        return self._norms[size]

    def banned_range(self, query: _Query) -> tuple[int, int, int, int] | None:
        """The query's banned placements in this level's placements (half-open), or None."""
        if query.banned is None:
            return None
        f = self.factor
        return tuple(-(-v // f) for v in query.banned)   # level placements r with f·r inside

    def ban(self, query: _Query, scores: np.ndarray, origin: tuple[int, int]) -> np.ndarray:
        """``scores`` of placements from ``origin`` (this level), with the banned ones set to 0."""
        banned = self.banned_range(query)
        if banned is None:
            return scores
        y0, y1, x0, x1 = banned
        rows = slice(max(y0 - origin[0], 0), max(y1 - origin[0], 0))
        cols = slice(max(x0 - origin[1], 0), max(x1 - origin[1], 0))
        scores[..., rows, cols] = 0.0
        return scores

    def scores(self, query: _Query) -> np.ndarray:
        """Scores of every valid placement, from the cached map spectrum."""
        corr = correlate(self.spectrum, query.spectrum(self.fft_shape), self.fft_shape,
                         self.valid(query.shape), real=query.real)
        return self.ban(query, normalize_scores(corr, query.energy, self.norms(query.shape)), (0, 0))

    def block_scores(self, query: _Query, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
        """Scores of placements ``rows × cols`` (half-open, inside the valid range).

        The whole range reuses the map spectrum; a smaller block is computed
        from the sub-image it covers.
        """
        (y0, y1), (x0, x1) = rows, cols
        if (y0, x0) == (0, 0) and (y1, x1) == self.valid(query.shape):
            return self.scores(query)
        h, w = query.shape
        shape = fft_shape((y1 - y0 + h - 1, x1 - x0 + w - 1))
        # As much of the map as the FFT holds (no zero padding to copy); the extra rows and columns
        # only reach placements past the block, which are cut off.
        sub = self.image[y0:y0 + shape[0], x0:x0 + shape[1]]
        corr = correlate(spectrum(sub, shape), query.spectrum(shape), shape, (y1 - y0, x1 - x0),
                         real=query.real)
        energies = window_energy(self.integral, (h, w), origin=(y0, x0), count=(y1 - y0, x1 - x0))
        norms = inverse_norms(energies, energy_floor(self.integral, (h, w)))
        return self.ban(query, normalize_scores(corr, query.energy, norms), (y0, x0))

    def window_scores(self, query: _Query, rows, cols) -> np.ndarray:
        """:meth:`block_scores`, sliced from the whole surface when the block covers much of it."""
        valid_rows, valid_cols = self.valid(query.shape)
        if 4 * (rows[1] - rows[0]) * (cols[1] - cols[0]) >= valid_rows * valid_cols:
            return self.scores(query)[rows[0]:rows[1], cols[0]:cols[1]]
        return self.block_scores(query, rows, cols)

    def boxes(self, query: _Query, centres: np.ndarray, margin: int, rows, cols) -> "_Boxes":
        """Scores of the placements around each centre, all boxes in one FFT batch.

        ``centres`` are (row, column) placements of this level, moved into the
        window ``rows × cols``. A box holds at least ``margin`` placements on
        each side of its centre and one more for the sub-pixel fit, and as
        many more as the fast FFT size it needs anyway holds; its answer may
        lie anywhere in it but that outer ring (where the map goes on) and
        outside the window.
        """
        valid_rows, valid_cols = self.valid(query.shape)
        h, w = query.shape
        shape = fft_shape((2 * margin + 3 + h - 1, 2 * margin + 3 + w - 1))
        count = (min(shape[0] - h + 1, valid_rows), min(shape[1] - w + 1, valid_cols))
        cy = np.clip(centres[:, 0], rows[0], rows[1] - 1).astype(np.intp)
        cx = np.clip(centres[:, 1], cols[0], cols[1] - 1).astype(np.intp)
        oy = np.clip(cy - (count[0] - 1) // 2, 0, valid_rows - count[0])
        ox = np.clip(cx - (count[1] - 1) // 2, 0, valid_cols - count[1])
        inner = np.column_stack([np.maximum(oy + (oy > 0), rows[0]) - oy,
                                 np.minimum(oy + count[0] - (oy + count[0] < valid_rows), rows[1]) - oy,
                                 np.maximum(ox + (ox > 0), cols[0]) - ox,
                                 np.minimum(ox + count[1] - (ox + count[1] < valid_cols), cols[1]) - ox])
        sub_h, sub_w = count[0] + h - 1, count[1] + w - 1
        subs = np.stack([self.image[y:y + sub_h, x:x + sub_w] for y, x in zip(oy, ox)])
        origins = np.column_stack([oy, ox])
        corr = correlate(spectrum(subs, shape), query.spectrum(shape), shape, count, real=query.real)
        norms = inverse_norms(box_energies(self.integral, (h, w), origins, count),
                              energy_floor(self.integral, (h, w)))
        scores = normalize_scores(corr, query.energy, norms)
        for box, origin in zip(scores, origins):
            self.ban(query, box, tuple(origin))
        return _Boxes(scores, origins, inner)

    def point_scores(self, query: _Query, places: np.ndarray) -> np.ndarray:
        """Scores of a few placements (rows, columns), each by one scalar product: no FFT."""
        h, w = query.shape
        t = query.template
        # vecdot conjugates t and sums each row: no copy of the (strided) window
        corr = np.array([np.vecdot(t, self.image[y:y + h, x:x + w]).sum() for y, x in places])
        places = np.asarray(places, np.intp)
        energies = box_energies(self.integral, (h, w), places, (1, 1))[:, 0, 0]
        scores = normalize_scores(corr, query.energy, inverse_norms(energies, energy_floor(self.integral, (h, w))))
        banned = self.banned_range(query)
        if banned is not None:
            y0, y1, x0, x1 = banned
            scores[(places[:, 0] >= y0) & (places[:, 0] < y1) & (places[:, 1] >= x0) & (places[:, 1] < x1)] = 0.0
        return scores


@dataclass
class _Boxes:
    """Score boxes around candidates: ``scores`` (K, bh, bw), their top-left ``origins`` (K, 2) in
    placements of the level, and the ``inner`` (y0, y1, x0, x1) region of each box, relative to its
    origin, where the candidate's answer may lie (the rest only serves the sub-pixel fit)."""

    scores: np.ndarray
    origins: np.ndarray
    inner: np.ndarray

    def maxima(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best inner placement of every box: rows, columns (of the level) and scores."""
        k, bh, bw = self.scores.shape
        ys, xs = np.arange(bh), np.arange(bw)
        inside = (((ys >= self.inner[:, 0, None]) & (ys < self.inner[:, 1, None]))[:, :, None]
                  & ((xs >= self.inner[:, 2, None]) & (xs < self.inner[:, 3, None]))[:, None, :])
        flat = np.where(inside, self.scores, -1.0).reshape(k, -1)
        best = flat.argmax(axis=1)
        iy, ix = np.divmod(best, bw)
        return iy + self.origins[:, 0], ix + self.origins[:, 1], flat[np.arange(k), best]

    def peak(self, index: int, exclusion: float) -> Peak:
        """The :class:`Peak` of box ``index`` in placements of the level (sub-pixel, local second)."""
        y0, y1, x0, x1 = (int(v) for v in self.inner[index])
        peak = peak_in(self.scores[index], (y0, y1, x0, x1), exclusion_px=exclusion)
        if peak.score <= 0:
            return peak
        return peak.shifted(int(self.origins[index, 1]) + x0, int(self.origins[index, 0]) + y0)

    def subpixel(self, index: int, iy: int, ix: int) -> tuple[float, float]:
        """Sub-pixel ``(y, x)`` of the level placement (iy, ix), which lies in box ``index``."""
        oy, ox = self.origins[index]
        x, y = subpixel_peak(self.scores[index], int(iy - oy), int(ix - ox))
        return y + oy, x + ox


def _peaks(scores: np.ndarray, count: int, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``count`` highest local maxima, pairwise farther than ``radius`` (Chebyshev), best first.

    Returns their integer ``(row, column)`` placements (K, 2) and scores (K,).
    """
    mask = local_maxima(scores) & (scores > 0)
    flat = np.flatnonzero(mask)
    values = scores.ravel()[flat]
    if flat.size > 32 * count:  # only the top few need sorting
        keep = np.argpartition(values, flat.size - 32 * count)[-32 * count:]
        flat, values = flat[keep], values[keep]
    order = np.argsort(values, kind="stable")[::-1]
    ys, xs = np.divmod(flat[order], scores.shape[1])
    values = values[order]
    alive = np.ones(len(order), bool)
    chosen: list[int] = []
    while len(chosen) < count and alive.any():
        first = int(np.argmax(alive))
        chosen.append(first)
        alive &= np.maximum(np.abs(ys - ys[first]), np.abs(xs - xs[first])) > radius
    return np.column_stack([ys[chosen], xs[chosen]]).astype(np.intp), values[chosen].astype(np.float64)


def _candidates(scores: np.ndarray, count: int, radius: int) -> list[tuple[float, float]]:
    """Sub-pixel ``(y, x)`` of the ``count`` highest local maxima, pairwise farther than ``radius``."""
    places, _ = _peaks(scores, count, radius)
    return [subpixel_peak(scores, iy, ix)[::-1] for iy, ix in places]


def _level_range(bounds: tuple[int, int], factor: int, limit: int) -> tuple[int, int]:
    """Placements of a level ``factor`` times coarser whose full-resolution equivalent lies in ``bounds``."""
    return -(-bounds[0] // factor), min((bounds[1] - 1) // factor + 1, limit)


class MapSearcher:
    """Schwartz-score search of one map feature image, precomputed for many queries.

    Parameters
    ----------
    image : (H, W) ndarray
        Map feature image, float32 or complex64 (other real dtypes are converted).
    levels : int, optional
        How many times the coarse level halves the map (0–4; 0 disables the
        coarse-to-fine search). By default the searcher picks the most
        reduction up to 2 (4× smaller) that the features survive
        (:func:`auto_levels`): 2 for smooth features such as I20 or
        normalized gray, 0 for sharp ones such as LoG-enhanced gray, whose
        coarse image depends on the sampling phase and would mislead the
        search. The chosen value is the ``levels`` attribute.

    Notes
    -----
    A global search of a template large enough (at least
    :data:`MIN_COARSE_SIDE` pixels a side once halved ``levels + 1`` times)
    starts one level coarser still: its best :data:`SEEDS_PER_CANDIDATE` ×
    ``candidates`` peaks are verified at ``levels`` in small boxes, and the
    verified answer is taken only if no other peak of that *candidate level*
    could beat it (:meth:`locate`); otherwise the search starts at ``levels``.

    Building costs the choice of ``levels`` (a few reduced crops), the FFTs
    of the two reduced maps, the self-tests that decide how the search runs
    on these features (phase robustness of both levels, whether the
    candidate level finds its own crops, whether a true peak is broad enough
    to climb: :func:`shift_robustness`) and the integral images of the
    energy; the full-resolution spectrum is computed on the first exhaustive
    search. Pickling keeps only the image and the options; the caches are
    rebuilt on unpickling (the bench ships maps to worker processes).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> texture = cv2.GaussianBlur(rng.standard_normal((400, 500)).astype(np.float32), (0, 0), 2)
    >>> searcher = MapSearcher(texture)
    >>> peak = searcher.locate(texture[100:160, 220:300])
    >>> peak.ix, peak.iy, round(peak.score, 4)
    (220, 100, 1.0)
    """

    def __init__(self, image, *, levels: int | None = None):
        if levels is not None and (isinstance(levels, bool) or not isinstance(levels, (int, np.integer))
                                   or not 0 <= levels <= 4):
            raise UserError(f"MapSearcher: levels={levels!r}; need an integer 0–4 (0 = no coarse level) "
                            "or None to choose from the features")
        self.image = as_feature(image, name="map")
        self._requested_levels = None if levels is None else int(levels)
        self._build()

    def _build(self) -> None:
        self._full = _Level(self.image, eager=False)
        if self._full.integral[-1, -1] <= 0.0:
            raise UserError(f"map: the {self.image.shape[0]}×{self.image.shape[1]} feature image is zero "
                            "everywhere, so nothing can match; rebuild the map from a survey with texture")
        requested = self._requested_levels
        self.levels = auto_levels(self.image) if requested is None else requested
        self._coarse = (_Level(reduce(self.image, self.levels), eager=True, factor=2 ** self.levels)
                        if self.levels else None)
        self._coarse_robustness = (phase_robustness(self.image, self.levels, coarse=self._coarse.image)
                                   if self.levels else 1.0)
        self._climbable = (self.levels > 0 and shift_robustness(self.image, max(1, 2 ** (self.levels - 1)))
                           >= MIN_SHIFT_ROBUSTNESS)
        self._seed_level, self._seed_robustness = None, 0.0
        if 1 <= self.levels < MAX_LEVELS:
            seeds = reduce(self._coarse.image, 1)
            robustness = phase_robustness(self.image, self.levels + 1, coarse=seeds)
            if robustness > 0.0:
                upper = _Level(seeds, eager=True, factor=2 ** (self.levels + 1))
                if self._ranks_its_crops(upper, self.levels + 1):
                    self._seed_level, self._seed_robustness = upper, robustness

    def _ranks_its_crops(self, level: "_Level", levels: int, samples: int = 8) -> bool:
        """Whether a search at ``levels`` finds map crops cut off its grid among its best few peaks.

        The crops of :func:`phase_robustness` are searched over the reduced
        map ``level``; each must be among its :data:`SEEDS_PER_CANDIDATE` best
        distinct peaks. Features whose reduced image stops telling places
        apart (the angle image, whose averages mean little where the angle
        wraps) fail, and the candidate level is not used.
        """
        crops = _off_grid_crops(self.image, levels, samples, seed=0)
        if crops is None:
            return False
        for i, j, crop in crops:
            query = _Query(reduce(crop, levels))
            if query.energy <= 0.0:
                continue
            places, _ = _peaks(level.scores(query), SEEDS_PER_CANDIDATE, 2)
            if not any(i <= py <= i + 1 and j <= px <= j + 1 for py, px in places):
                return False
        return True

    def __getstate__(self) -> dict:
        return {"image": self.image, "levels": self._requested_levels}

    def __setstate__(self, state: dict) -> None:
        self.image, self._requested_levels = state["image"], state["levels"]
        self._build()

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the map."""
        return self.image.shape

    def _template(self, template) -> np.ndarray:
        t = as_feature(template, name="template")
        check_template(self.image, t)
        if t.dtype.kind == "c" and self.image.dtype.kind == "f":
            raise UserError("template: complex template but the map is real; compute both with the same "
                            "feature function")
        return t.astype(self.image.dtype, copy=False)

    def _window(self, window, size):
        """Inclusive ``(x0, y0, x1, y1)`` → the integer window and its half-open ranges clipped to the map.

        Returns ``(x0, y0, x1, y1)`` as integers (floor/ceil, so fractional
        bounds widen the window) and the clipped ``(rows, cols)`` ranges;
        ``window=None`` is every valid placement.
        """
        rows, cols = self._full.valid(size)
        if window is None:
            return (0, 0, cols - 1, rows - 1), ((0, rows), (0, cols))
        try:
            bounds = tuple(float(v) for v in window)
        except (TypeError, ValueError):
            bounds = ()
        if len(bounds) != 4:
            raise UserError(f"window={window!r}: need four numbers (x0, y0, x1, y1) of top-left "
                            "placements in map pixels")
        if not all(math.isfinite(v) for v in bounds) or bounds[2] < bounds[0] or bounds[3] < bounds[1]:
            raise UserError(f"window={window!r}: need finite x0 ≤ x1 and y0 ≤ y1 (map pixels)")
        x0, y0 = math.floor(bounds[0]), math.floor(bounds[1])
        x1, y1 = math.ceil(bounds[2]), math.ceil(bounds[3])
        return (x0, y0, x1, y1), ((max(y0, 0), min(y1 + 1, rows)), (max(x0, 0), min(x1 + 1, cols)))

    def scores(self, template, *, window=None) -> np.ndarray:
        """Schwartz scores of ``template`` at every placement, or in a window of placements.

        Parameters
        ----------
        template : (h, w) ndarray
            Template in the map's features (real for a real map).
        window : (x0, y0, x1, y1), optional
            Inclusive range of top-left placements (x = column, y = row);
            only that block is computed, from the sub-image it covers.

        Returns
        -------
        ndarray of float32
            Shape (H − h + 1, W − w + 1), or (y1 − y0 + 1, x1 − x0 + 1) for a
            window (placements outside the map score 0). Same values as
            :func:`methods.core.scores.schwartz_scores`.
        """
        t = self._template(template)
        (wx0, wy0, wx1, wy1), ((y0, y1), (x0, x1)) = self._window(window, t.shape)
        out = np.zeros((wy1 - wy0 + 1, wx1 - wx0 + 1), np.float32)
        if y1 > y0 and x1 > x0:
            out[y0 - wy0:y1 - wy0, x0 - wx0:x1 - wx0] = self._full.block_scores(_Query(t), (y0, y1), (x0, x1))
        return out

    def locate(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
               exclusion_px: float | None = None, exclude=None) -> Peak:
        """Best full-resolution placement of ``template``, sub-pixel, with the next distinct peak.

        Parameters
        ----------
        template : (h, w) ndarray
            Template in the map's features.
        window : (x0, y0, x1, y1), optional
            Inclusive range of top-left placements to search (tracking),
            clipped to the map; default every placement.
        coarse : bool, optional
            Search coarse-to-fine (default) or exhaustively at full
            resolution. Windows with at most :data:`EXHAUSTIVE_PLACEMENTS`
            placements (a radius up to 64 px) are always searched exhaustively,
            which is faster there.
        candidates : int, optional
            How wide the coarse stages look: a coarse level passes on its
            best :data:`SEEDS_PER_CANDIDATE` × ``candidates`` distinct peaks,
            best first, and each is examined (verified or refined) only while
            its coarse score could still beat the best found so far; the
            candidate level hands its best ``candidates`` verified peaks on.
        exclusion_px : float, optional
            Radius (px, Chebyshev) that separates distinct peaks; default 8.
        exclude : (x0, y0, x1, y1), optional
            Inclusive range of top-left placements that may not be the answer
            (every level scores them 0): a null sample's true place, so that
            the search finds the best *false* place in one pass.

        Returns
        -------
        Peak
            Top-left placement in map pixels; ``Peak.none()`` (score 0) for a
            zero-energy template or a window outside the map. Coarse-to-fine,
            ``second`` is the best other refined candidate, a local peak
            beside the best one or the runner-up's score at its place: a
            lower bound of the exhaustive ``second``.
        """
        t = self._template(template)
        exclusion = 8.0 if exclusion_px is None else float(exclusion_px)
        if not (math.isfinite(exclusion) and exclusion >= 0):
            raise UserError(f"exclusion_px={exclusion_px}; need a finite radius ≥ 0 px")
        if isinstance(candidates, bool) or not isinstance(candidates, (int, np.integer)) or candidates < 1:
            raise UserError(f"candidates={candidates!r}; need an integer ≥ 1")
        _, (rows, cols) = self._window(window, t.shape)
        query = _Query(t)
        if exclude is not None:
            x0, y0, x1, y1 = (int(v) for v in exclude)
            query.banned = (y0, y1 + 1, x0, x1 + 1)
        if rows[1] <= rows[0] or cols[1] <= cols[0] or query.energy <= 0.0:
            return Peak.none()
        factor = 2 ** self.levels
        exhaustive = (not coarse or self._coarse is None or min(t.shape) < MIN_COARSE_SIDE * factor
                      or (rows[1] - rows[0]) * (cols[1] - cols[0]) <= EXHAUSTIVE_PLACEMENTS)
        if exhaustive:
            return self._block_peak(query, rows, cols, exclusion)
        return self._coarse_to_fine(query, rows, cols, int(candidates), exclusion)

    def climb(self, template, place: Peak, *, window=None, stride: int = 1, steps: int = 4) -> Peak:
        """The full-resolution peak reached from ``place`` by climbing on single scalar products.

        For a template that changed a little from the one that found
        ``place`` (the query turned back by its yaw): from the placement,
        score it and its four neighbours, move to the best while that is a
        neighbour (at most ``steps`` moves, inside ``window``), and fit a
        parabola along each axis. Five scores instead of a windowed FFT
        search. Meant for smooth features, whose peak is broad (a sharp one
        may be missed from a pixel away).

        Parameters
        ----------
        template : (h, w) ndarray
            The template sampled every ``stride`` pixels: its pixel (i, j)
            is matched with map pixel (y + stride·i, x + stride·j).
        place : Peak
            Starting top-left placement.
        window : (x0, y0, x1, y1), optional
            Inclusive placements the answer must stay in; default all.
        stride : int
            Sampling step of the template (smooth features keep their peak
            at a step of a few pixels, for a fraction of the cost).
        steps : int
            Most moves.

        Returns
        -------
        Peak
            Sub-pixel placement and its Schwartz score over the sampled
            pixels; ``second`` is 0.
        """
        t = self._template(template)
        h, w = (t.shape[0] - 1) * stride + 1, (t.shape[1] - 1) * stride + 1   # the map area it spans
        _, (rows, cols) = self._window(window, (h, w))
        if rows[1] <= rows[0] or cols[1] <= cols[0]:
            return Peak.none()
        energy = template_energy(t)
        flat = t.ravel()
        valid_rows, valid_cols = self._full.valid((h, w))
        known: dict[tuple[int, int], float] = {}

        def score_new(places) -> None:   # all at once: one scalar product per place, no Python loop over pixels
            new = [p for p in dict.fromkeys(places) if p not in known]
            if not new:
                return
            stack = np.stack([self.image[y:y + h:stride, x:x + w:stride] for y, x in new]).reshape(len(new), -1)
            corr = np.abs(np.vecdot(flat, stack))
            norms = np.sqrt(energy * np.vecdot(stack, stack).real.astype(np.float64))
            values = np.divide(corr, norms, out=np.zeros(len(new)), where=norms > 0)
            known.update(zip(new, values.tolist()))

        def score(y: int, x: int) -> float:
            score_new([(y, x)])
            return known[(y, x)]

        cy = min(max(int(place.iy), rows[0]), rows[1] - 1)
        cx = min(max(int(place.ix), cols[0]), cols[1] - 1)
        for move in range(steps + 1):
            cross = [(cy, cx), (cy - 1, cx), (cy + 1, cx), (cy, cx - 1), (cy, cx + 1)]
            score_new([(y, x) for y, x in cross if 0 <= y < valid_rows and 0 <= x < valid_cols])
            inside = [p for p in cross if rows[0] <= p[0] < rows[1] and cols[0] <= p[1] < cols[1]]
            top = max(inside, key=lambda p: (known[p], p == (cy, cx)))
            if top == (cy, cx) or move == steps:
                break
            cy, cx = top
        best = score(cy, cx)
        if best <= 0.0:
            return Peak.none()

        def offset(before, after) -> float:   # parabola along one axis, through the map's neighbours
            if not all(0 <= y < valid_rows and 0 <= x < valid_cols for y, x in (before, after)):
                return 0.0
            return subpixel_peak(np.array([[score(*before), best, score(*after)]], np.float32), 0, 1)[0] - 1.0

        return Peak(cx + offset((cy, cx - 1), (cy, cx + 1)), cy + offset((cy - 1, cx), (cy + 1, cx)),
                    min(best, 1.0), 0.0, cx, cy)

    def _coarse_to_fine(self, query: _Query, rows, cols, count: int, exclusion: float) -> Peak:
        # A null sample (its true place banned) starts at ``levels``: with the true place gone no
        # peak stands out on a floor that does not repeat, so the candidate level cannot decide.
        seeds = None if query.banned is not None else self._verified_seeds(query, rows, cols, count, exclusion)
        if seeds is None:
            seeds = self._level_seeds(query, rows, cols, count, exclusion)
        if seeds is None:   # no placement of the coarse level lies in the window
            return self._block_peak(query, rows, cols, exclusion)
        return self._refine(query, *seeds, rows, cols, exclusion)

    def _level_seeds(self, query: _Query, rows, cols, count: int, exclusion: float):
        """Sub-pixel ``(y, x)`` placements at ``levels`` of the best ``SEEDS_PER_CANDIDATE × count``
        coarse peaks in the window, and their scores (best first); None when the window holds no
        coarse placement. :meth:`_refine` examines them while they could still win."""
        factor = 2 ** self.levels
        small = query.reduced(self.levels)
        valid_rows, valid_cols = self._coarse.valid(small.shape)
        crows, ccols = _level_range(rows, factor, valid_rows), _level_range(cols, factor, valid_cols)
        if crows[1] <= crows[0] or ccols[1] <= ccols[0]:
            return None
        surface = self._coarse.window_scores(small, crows, ccols)
        places, values = _peaks(surface, SEEDS_PER_CANDIDATE * count, max(2, math.ceil(exclusion / factor)))
        if len(places) == 0:
            return None
        seeds = np.array([subpixel_peak(surface, iy, ix)[::-1] for iy, ix in places]) + (crows[0], ccols[0])
        return seeds, values

    def _verified_seeds(self, query: _Query, rows, cols, count: int, exclusion: float):
        """Seeds at ``levels`` (as :meth:`_level_seeds`) from the candidate level one halving coarser,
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
        upper = self._seed_level
        factor = 2 ** (self.levels + 1)
        if upper is None or min(query.shape) < MIN_COARSE_SIDE * factor:
            return None
        small = query.reduced(self.levels + 1)
        valid_rows, valid_cols = upper.valid(small.shape)
        srows, scols = _level_range(rows, factor, valid_rows), _level_range(cols, factor, valid_cols)
        if srows[1] <= srows[0] or scols[1] <= scols[0]:
            return None
        surface = upper.window_scores(small, srows, scols)
        wanted = SEEDS_PER_CANDIDATE * count
        places, values = _peaks(surface, wanted + 1, max(2, math.ceil(exclusion / factor)))
        if len(places) == 0:
            return None
        middle = query.reduced(self.levels)
        valid_rows, valid_cols = self._coarse.valid(middle.shape)
        lrows = _level_range(rows, factor // 2, valid_rows)
        lcols = _level_range(cols, factor // 2, valid_cols)
        if lrows[1] <= lrows[0] or lcols[1] <= lcols[0]:
            return None
        # Verify best first, ``count`` at a time, until no unverified peak could win.
        found: list[tuple[float, int, int, float, float]] = []   # (score, row, column, y, x) at ``levels``
        for start in range(0, min(wanted, len(places)), count):
            coarse = np.array([subpixel_peak(surface, iy, ix)[::-1] for iy, ix in places[start:start + count]])
            centres = np.rint(2.0 * (coarse + (srows[0], scols[0]))).astype(np.intp)
            boxes = self._coarse.boxes(middle, centres, 2 + 2, lrows, lcols)
            iy, ix, scores = boxes.maxima()
            found += [(float(scores[k]), int(iy[k]), int(ix[k]), *boxes.subpixel(k, iy[k], ix[k]))
                      for k in range(len(scores)) if scores[k] > 0]
            following = start + count
            bound = float(values[following]) if following < len(values) else 0.0
            if found and bound <= self._seed_robustness * max(f[0] for f in found):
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

    def _refine(self, query: _Query, seeds: np.ndarray, seed_scores: np.ndarray, rows, cols,
                exclusion: float) -> Peak:
        """Best full-resolution peak near the seeds (placements at ``levels``, best first).

        The best seed is refined first; the others only if their coarse score
        could still beat it (above ρ × its full-resolution score, ρ the phase
        robustness of ``levels``, as in :meth:`_verified_seeds`), in one batch.
        ``second`` is the best refined other peak, or else the score of the
        runner-up seed at its place (one scalar product): either is a lower
        bound of the exhaustive second.
        """
        def refine(chosen: np.ndarray, bar: float = 0.0) -> list[Peak]:
            if self._climbable:
                return self._climb_seeds(query, chosen, rows, cols)
            return self._refine_boxes(query, chosen, rows, cols, exclusion, bar)

        refined = refine(seeds[:1])
        bar = self._coarse_robustness * refined[0].score
        rest = [k for k in range(1, len(seeds)) if seed_scores[k] > bar]
        if rest:
            refined += refine(seeds[rest], bar)
        best = max(refined, key=lambda p: p.score)
        if best.score <= 0:
            return Peak.none()
        others = [p.score for p in refined if max(abs(p.ix - best.ix), abs(p.iy - best.iy)) > exclusion]
        if len(seeds) > 1 and not rest:
            others.append(self._runner_up(query, 2 ** self.levels * seeds[1], best, rows, cols, exclusion))
        return Peak(best.x, best.y, best.score, max([best.second, *others]), best.ix, best.iy)

    def _runner_up(self, query: _Query, seed: np.ndarray, best: Peak, rows, cols, exclusion: float) -> float:
        """Score at the placement nearest a full-resolution seed (inside the window), if distinct from ``best``."""
        y = min(max(int(round(seed[0])), rows[0]), rows[1] - 1)
        x = min(max(int(round(seed[1])), cols[0]), cols[1] - 1)
        if max(abs(y - best.iy), abs(x - best.ix)) <= exclusion:
            return 0.0
        return float(self._full.point_scores(query, np.array([(y, x)]))[0])

    def _climb_seeds(self, query: _Query, seeds: np.ndarray, rows, cols) -> list[Peak]:
        """Full-resolution peak near each seed by hill climbing on single scores (smooth features).

        From the placement nearest the seed, move to the best of its 3 × 3
        neighbourhood (inside the window) until the centre is best, at most
        as far as a refinement box would reach. Each score is one scalar
        product, far cheaper than the FFT of a box of a large template.
        ``second`` is left 0 (no box to look for other peaks in).
        """
        factor = 2 ** self.levels
        valid_rows, valid_cols = self._full.valid(query.shape)
        known: dict[tuple[int, int], float] = {}

        def score(places) -> None:
            new = [p for p in dict.fromkeys(places) if p not in known]
            if new:
                known.update(zip(new, self._full.point_scores(query, np.array(new)).tolist()))

        peaks = []
        for sy, sx in factor * seeds:
            cy = min(max(int(round(sy)), rows[0]), rows[1] - 1)
            cx = min(max(int(round(sx)), cols[0]), cols[1] - 1)
            for _ in range(factor + 2):
                ring = [(y, x) for y in range(max(cy - 1, rows[0]), min(cy + 2, rows[1]))
                        for x in range(max(cx - 1, cols[0]), min(cx + 2, cols[1]))]
                score(ring)
                top = max(ring, key=lambda p: (known[p], p == (cy, cx)))
                if top == (cy, cx):
                    break
                cy, cx = top
            # The sub-pixel fit uses the neighbours the map has (outside the window too), as a box would.
            ys = [y for y in (cy - 1, cy, cy + 1) if 0 <= y < valid_rows]
            xs = [x for x in (cx - 1, cx, cx + 1) if 0 <= x < valid_cols]
            score([(y, cx) for y in ys] + [(cy, x) for x in xs])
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

    def _refine_boxes(self, query: _Query, seeds: np.ndarray, rows, cols, exclusion: float,
                      bar: float = 0.0) -> list[Peak]:
        """Full-resolution peak of a box around each seed, all boxes in one FFT batch.

        A box whose best placement lies on an edge the window lets it cross
        climbs on (:meth:`_climb`), so a seed a few pixels off still finds its
        peak. Boxes whose best stays below ``bar`` cannot hold the answer:
        they give only their score and place (no climb, no sub-pixel fit).
        """
        factor = 2 ** self.levels
        margin = factor + 2
        boxes = self._full.boxes(query, np.rint(factor * seeds).astype(np.intp), margin, rows, cols)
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
            refined.append(self._climb(query, iy, ix, rows, cols, margin, exclusion) if at_edge
                           else boxes.peak(k, exclusion))
        return refined

    def _block_peak(self, query: _Query, rows, cols, exclusion: float) -> Peak:
        """Peak among placements ``rows × cols``, with one pixel of margin for the sub-pixel fit."""
        (y0, y1), (x0, x1) = rows, cols
        valid_rows, valid_cols = self._full.valid(query.shape)
        my0, mx0 = max(y0 - 1, 0), max(x0 - 1, 0)
        my1, mx1 = min(y1 + 1, valid_rows), min(x1 + 1, valid_cols)
        block = self._full.block_scores(query, (my0, my1), (mx0, mx1))
        peak = peak_in(block, (y0 - my0, y1 - my0, x0 - mx0, x1 - mx0), exclusion_px=exclusion)
        return peak.shifted(x0, y0) if peak.score > 0 else peak

    def _climb(self, query: _Query, y: float, x: float, rows, cols, margin: int, exclusion: float,
               steps: int = 4) -> Peak:
        """Refine a coarse guess in a (2·margin+1)² box inside ``rows × cols``.

        The box moves to the maximum while that lies on a border the window
        lets it cross, so a guess a few pixels off still climbs to the peak.
        """
        cy, cx = int(round(y)), int(round(x))
        peak = Peak.none()
        for _ in range(steps):
            box_rows = (max(cy - margin, rows[0]), min(cy + margin + 1, rows[1]))
            box_cols = (max(cx - margin, cols[0]), min(cx + margin + 1, cols[1]))
            if box_rows[1] <= box_rows[0] or box_cols[1] <= box_cols[0]:
                return peak
            peak = self._block_peak(query, box_rows, box_cols, exclusion)
            at_edge = ((peak.iy == box_rows[0] > rows[0]) or (peak.iy == box_rows[1] - 1 < rows[1] - 1)
                       or (peak.ix == box_cols[0] > cols[0]) or (peak.ix == box_cols[1] - 1 < cols[1] - 1))
            if peak.score <= 0 or not at_edge:
                return peak
            cy, cx = peak.iy, peak.ix
        return peak
