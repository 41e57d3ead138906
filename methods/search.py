"""Fast Schwartz-score search of one map for many templates (issue 6).

:class:`MapSearcher` keeps what every query reuses — the map's spectrum at a
fast FFT size, the integral image of its energy, the window norms per
template shape — and answers three kinds of question:

* ``scores(t)``: the same surface as :func:`methods.similarity.schwartz_scores`;
* ``locate(t)``: global search, coarse-to-fine by default: the template and
  the map are reduced 2**levels times (``cv2.pyrDown``, real and imaginary
  parts apart), the best few distinct coarse peaks are refined at full
  resolution in small windows that climb to the local maximum. Features too
  sharp to survive the reduction (LoG) are searched exhaustively instead;
* ``locate(t, window=...)``: only the placements in a window, computed on the
  sub-image alone (tracking).

The thesis shrank its ~2000×2000 map to make the search bearable
(Section 4.4); coarse-to-fine keeps full resolution for the answer.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from datasets.errors import UserError

from .features import as_feature
from .similarity import (Peak, check_template, correlate, energy_floor, energy_integral, fft_shape,
                         inverse_norms, local_maxima, normalize_scores, peak_in, spectrum,
                         subpixel_peak, template_energy, window_energy)

__all__ = ["MapSearcher", "auto_levels", "phase_robustness", "reduce"]

#: Coarse search needs templates at least this many coarse pixels on each side; else full search.
MIN_COARSE_SIDE = 8

#: The most the automatic choice of ``levels`` reduces the map (2 → 4× smaller).
AUTO_LEVELS = 2

#: A coarse level is used automatically only if crops cut at the worst sampling phase still score
#: at least this much against the reduced map at their place (see :func:`phase_robustness`).
MIN_PHASE_ROBUSTNESS = 0.8

#: Windows with at most this many placements (radius ≤ 64 px) are searched exhaustively: one FFT
#: of the sub-image is then cheaper than the coarse level plus the refinement of its candidates.
EXHAUSTIVE_PLACEMENTS = 129 * 129


def reduce(image: np.ndarray, levels: int) -> np.ndarray:
    """Halve an image ``levels`` times with ``cv2.pyrDown`` (complex: real and imaginary parts apart).

    Pixel (i, j) of the result is centred on pixel (2**levels·i, 2**levels·j)
    of the input, for maps and templates alike, so a coarse placement times
    2**levels is a full-resolution placement.
    """
    if image.dtype.kind == "c":
        real, imag = reduce(image.real.copy(), levels), reduce(image.imag.copy(), levels)
        out = np.empty(real.shape, np.complex64)
        out.real, out.imag = real, imag
        return out
    for _ in range(levels):
        image = cv2.pyrDown(image)
    return image


def phase_robustness(image: np.ndarray, levels: int, *, samples: int = 8, seed: int = 0) -> float:
    """How well a coarse search at ``levels`` can see a template that does not sit on the coarse grid.

    Crops of the map cut half a coarse pixel off the grid are reduced like a
    query and scored (Schwartz) against the reduced map at their place. Smooth
    features (I20, gray) keep scores near 1; sharp ones (LoG-enhanced gray)
    lose most of their energy to the sampling phase, and a coarse search
    would then miss the true place.

    Returns
    -------
    float
        Mean score over the crops with energy; 0 if the map is too small or
        empty for the test.
    """
    factor = 2 ** levels
    big_h, big_w = image.shape
    h, w = (min(n // 3, side) // factor * factor for n, side in zip(image.shape, (128, 160)))
    if min(h, w) < MIN_COARSE_SIDE * factor:
        return 0.0
    coarse = reduce(image, levels)
    rng = np.random.default_rng(seed)
    scores = []
    for _ in range(samples):
        i = int(rng.integers(0, (big_h - h) // factor))
        j = int(rng.integers(0, (big_w - w) // factor))
        y, x = i * factor + factor // 2, j * factor + factor // 2
        small = reduce(np.ascontiguousarray(image[y:y + h, x:x + w]), levels)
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


class _Query:
    """A template with what its searches reuse: its energy and its spectrum per FFT size."""

    def __init__(self, template: np.ndarray):
        self.template = template
        self.shape = template.shape
        self.real = template.dtype.kind == "f"
        self.energy = template_energy(template)
        self._spectra: dict[tuple[int, int], np.ndarray] = {}

    def spectrum(self, shape) -> np.ndarray:
        if shape not in self._spectra:
            self._spectra[shape] = spectrum(self.template, shape)
        return self._spectra[shape]


class _Level:
    """One resolution of the map: spectrum, energy integral and window norms per template shape."""

    def __init__(self, image: np.ndarray, *, eager: bool):
        self.image = image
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

    def scores(self, query: _Query) -> np.ndarray:
        """Scores of every valid placement, from the cached map spectrum."""
        corr = correlate(self.spectrum, query.spectrum(self.fft_shape), self.fft_shape,
                         self.valid(query.shape), real=query.real)
        return normalize_scores(corr, query.energy, self.norms(query.shape))

    def block_scores(self, query: _Query, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
        """Scores of placements ``rows × cols`` (half-open, inside the valid range).

        The whole range reuses the map spectrum; a smaller block is computed
        from the sub-image it covers.
        """
        (y0, y1), (x0, x1) = rows, cols
        if (y0, x0) == (0, 0) and (y1, x1) == self.valid(query.shape):
            return self.scores(query)
        h, w = query.shape
        sub = self.image[y0:y1 + h - 1, x0:x1 + w - 1]
        shape = fft_shape(sub.shape)
        corr = correlate(spectrum(sub, shape), query.spectrum(shape), shape, (y1 - y0, x1 - x0),
                         real=query.real)
        energies = window_energy(self.integral, (h, w), origin=(y0, x0), count=(y1 - y0, x1 - x0))
        norms = inverse_norms(energies, energy_floor(self.integral, (h, w)))
        return normalize_scores(corr, query.energy, norms)


def _candidates(scores: np.ndarray, count: int, radius: int) -> list[tuple[float, float]]:
    """Sub-pixel ``(y, x)`` of the ``count`` highest local maxima, pairwise farther than ``radius``."""
    mask = local_maxima(scores) & (scores > 0)
    flat = np.flatnonzero(mask)
    if flat.size == 0:
        return []
    values = scores.ravel()[flat]
    if flat.size > 32 * count:  # only the top few need sorting
        keep = np.argpartition(values, flat.size - 32 * count)[-32 * count:]
        flat, values = flat[keep], values[keep]
    order = flat[np.argsort(values)[::-1]]
    chosen: list[tuple[int, int]] = []
    for index in order:
        iy, ix = divmod(int(index), scores.shape[1])
        if all(max(abs(iy - y), abs(ix - x)) > radius for y, x in chosen):
            chosen.append((iy, ix))
            if len(chosen) == count:
                break
    return [subpixel_peak(scores, iy, ix)[::-1] for iy, ix in chosen]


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
    Building costs the choice of ``levels`` (a few reduced crops), one FFT of
    the reduced map and the integral image of the full map's energy; the
    full-resolution spectrum is computed on the first exhaustive search. Pickling keeps only the image and the options;
    the caches are rebuilt on unpickling (the bench ships maps to worker
    processes).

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
        self._coarse = _Level(reduce(self.image, self.levels), eager=True) if self.levels else None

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
            :func:`methods.similarity.schwartz_scores`.
        """
        t = self._template(template)
        (wx0, wy0, wx1, wy1), ((y0, y1), (x0, x1)) = self._window(window, t.shape)
        out = np.zeros((wy1 - wy0 + 1, wx1 - wx0 + 1), np.float32)
        if y1 > y0 and x1 > x0:
            out[y0 - wy0:y1 - wy0, x0 - wx0:x1 - wx0] = self._full.block_scores(_Query(t), (y0, y1), (x0, x1))
        return out

    def locate(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
               exclusion_px: float | None = None) -> Peak:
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
            How many distinct coarse peaks are refined at full resolution.
        exclusion_px : float, optional
            Radius (px, Chebyshev) that separates distinct peaks; default 8.

        Returns
        -------
        Peak
            Top-left placement in map pixels; ``Peak.none()`` (score 0) for a
            zero-energy template or a window outside the map. Coarse-to-fine,
            ``second`` is the best other refined candidate (or a local peak
            beside the best one), a lower bound of the exhaustive ``second``.
        """
        t = self._template(template)
        exclusion = 8.0 if exclusion_px is None else float(exclusion_px)
        if not (math.isfinite(exclusion) and exclusion >= 0):
            raise UserError(f"exclusion_px={exclusion_px}; need a finite radius ≥ 0 px")
        if isinstance(candidates, bool) or not isinstance(candidates, (int, np.integer)) or candidates < 1:
            raise UserError(f"candidates={candidates!r}; need an integer ≥ 1")
        _, (rows, cols) = self._window(window, t.shape)
        query = _Query(t)
        if rows[1] <= rows[0] or cols[1] <= cols[0] or query.energy <= 0.0:
            return Peak.none()
        factor = 2 ** self.levels
        exhaustive = (not coarse or self._coarse is None or min(t.shape) < MIN_COARSE_SIDE * factor
                      or (rows[1] - rows[0]) * (cols[1] - cols[0]) <= EXHAUSTIVE_PLACEMENTS)
        if exhaustive:
            return self._block_peak(query, rows, cols, exclusion)
        return self._coarse_to_fine(query, rows, cols, int(candidates), exclusion)

    def _coarse_to_fine(self, query: _Query, rows, cols, count: int, exclusion: float) -> Peak:
        factor = 2 ** self.levels
        small = _Query(reduce(query.template, self.levels))
        coarse_rows, coarse_cols = self._coarse.valid(small.shape)
        # Coarse placements whose full-resolution equivalent lies in the window.
        crows = (-(-rows[0] // factor), min((rows[1] - 1) // factor + 1, coarse_rows))
        ccols = (-(-cols[0] // factor), min((cols[1] - 1) // factor + 1, coarse_cols))
        if crows[1] <= crows[0] or ccols[1] <= ccols[0]:
            return self._block_peak(query, rows, cols, exclusion)
        if 4 * (crows[1] - crows[0]) * (ccols[1] - ccols[0]) >= coarse_rows * coarse_cols:
            # a large window: slicing the surface from the cached coarse spectrum is cheaper
            surface = self._coarse.scores(small)[crows[0]:crows[1], ccols[0]:ccols[1]]
        else:
            surface = self._coarse.block_scores(small, crows, ccols)
        refined = [self._climb(query, factor * (crows[0] + y), factor * (ccols[0] + x), rows, cols,
                               factor + 2, exclusion)
                   for y, x in _candidates(surface, count, max(2, math.ceil(exclusion / factor)))]
        if not refined:
            return Peak.none()
        best = max(refined, key=lambda p: p.score)
        others = [p.score for p in refined if max(abs(p.ix - best.ix), abs(p.iy - best.iy)) > exclusion]
        return Peak(best.x, best.y, best.score, max([best.second, *others]), best.ix, best.iy)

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
