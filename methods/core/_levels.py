"""One resolution of a map as the searcher scores it, and the templates it scores.

:class:`Level` keeps a map level's spectrum, energy integral and window
norms; :class:`Query` a template's energy, spectra and reductions;
:class:`ScoreBoxes` the small score boxes a search refines candidates in.
All scores are the Schwartz score of :mod:`methods.core._scores`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._peaks import Peak, peak_in, subpixel_peak
from ._pyramid import reduce
from ._scores import (
    box_energies,
    correlate,
    energy_floor,
    energy_integral,
    fft_shape,
    inverse_norms,
    normalize_scores,
    spectrum,
    template_energy,
    window_energy,
)


class Query:
    """A template with what its searches reuse: energy, spectrum per FFT size, reduced versions."""

    def __init__(self, template: np.ndarray):
        self.template = template
        self.shape = template.shape
        self.real = template.dtype.kind == "f"
        self._energy: float | None = None
        self._spectra: dict[tuple[int, int], np.ndarray] = {}
        self._reduced: dict[int, Query] = {}   # not {0: self}: a cycle would keep the spectra until a GC
        #: keep the surface the search ranks its places on (:meth:`MapSearcher.locate_with_evidence`)
        self.keep_surface = False
        #: that surface, its level's factor and the placement of its pixel (0, 0) at that level
        self.surface: tuple[np.ndarray, int, tuple[int, int]] | None = None
        #: boxes of full-resolution placements (y0, y1, x0, x1), half-open, that this search must not
        #: answer (a null sample's true place, the candidates already found); every level scores them 0
        self.banned: tuple[tuple[int, int, int, int], ...] = ()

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

    def reduced(self, levels: int) -> "Query":
        """The template halved ``levels`` times (each level from the one above it)."""
        if levels == 0:
            return self
        if levels not in self._reduced:
            self._reduced[levels] = Query(reduce(self.reduced(levels - 1).template, 1))
            self._reduced[levels].banned = self.banned
        return self._reduced[levels]


class Level:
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

    def banned_ranges(self, query: Query) -> list[tuple[int, int, int, int]]:
        """The query's banned boxes in this level's placements (half-open)."""
        f = self.factor
        return [tuple(-(-v // f) for v in box) for box in query.banned]   # level placements r with f·r inside

    def ban(self, query: Query, scores: np.ndarray, origin: tuple[int, int]) -> np.ndarray:
        """``scores`` of placements from ``origin`` (this level), with the banned ones set to 0."""
        for y0, y1, x0, x1 in self.banned_ranges(query):
            rows = slice(max(y0 - origin[0], 0), max(y1 - origin[0], 0))
            cols = slice(max(x0 - origin[1], 0), max(x1 - origin[1], 0))
            scores[..., rows, cols] = 0.0
        return scores

    def scores(self, query: Query) -> np.ndarray:
        """Scores of every valid placement, from the cached map spectrum."""
        corr = correlate(self.spectrum, query.spectrum(self.fft_shape), self.fft_shape,
                         self.valid(query.shape), real=query.real)
        return self.ban(query, normalize_scores(corr, query.energy, self.norms(query.shape)), (0, 0))

    def block_scores(self, query: Query, rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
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

    def window_scores(self, query: Query, rows, cols) -> np.ndarray:
        """:meth:`block_scores`, sliced from the whole surface when the block covers much of it."""
        valid_rows, valid_cols = self.valid(query.shape)
        if 4 * (rows[1] - rows[0]) * (cols[1] - cols[0]) >= valid_rows * valid_cols:
            return self.scores(query)[rows[0]:rows[1], cols[0]:cols[1]]
        return self.block_scores(query, rows, cols)

    def boxes(self, query: Query, centres: np.ndarray, margin: int, rows, cols) -> "ScoreBoxes":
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
        return ScoreBoxes(scores, origins, inner)

    def point_scores(self, query: Query, places: np.ndarray) -> np.ndarray:
        """Scores of a few placements (rows, columns), each by one scalar product: no FFT."""
        h, w = query.shape
        t = query.template
        # vecdot conjugates t and sums each row: no copy of the (strided) window
        corr = np.array([np.vecdot(t, self.image[y:y + h, x:x + w]).sum() for y, x in places])
        places = np.asarray(places, np.intp)
        energies = box_energies(self.integral, (h, w), places, (1, 1))[:, 0, 0]
        scores = normalize_scores(corr, query.energy, inverse_norms(energies, energy_floor(self.integral, (h, w))))
        for y0, y1, x0, x1 in self.banned_ranges(query):
            scores[(places[:, 0] >= y0) & (places[:, 0] < y1) & (places[:, 1] >= x0) & (places[:, 1] < x1)] = 0.0
        return scores


@dataclass
class ScoreBoxes:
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


def level_range(bounds: tuple[int, int], factor: int, limit: int) -> tuple[int, int]:
    """Placements of a level ``factor`` times coarser whose full-resolution equivalent lies in ``bounds``."""
    return -(-bounds[0] // factor), min((bounds[1] - 1) // factor + 1, limit)
