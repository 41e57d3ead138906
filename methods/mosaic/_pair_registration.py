"""Register two overlapping pictures: where does b sit relative to a?

Every mosaicing strategy needs the same step: two frames (or two mosaiced
columns) that overlap by a known nominal offset, and a bounded search for the
true offset around it. The thesis scores each candidate offset with the
Schwartz score (eq. 4.11) of the *common area*; for the phase-correlation
baseline the score is the Kuglin–Hines surface instead.

Unlike a template search (template wholly inside the image), the common area
here changes with the offset: a seam of 16 px searched ±16 px would leave no
template at all. So the score is computed over exactly the pixels both
pictures cover at each offset (masked correlation, as in Padfield's masked
normalized cross-correlation), with FFTs. Offsets whose common area falls
below ``min_overlap`` of the nominal one are not considered, because a tiny
common area scores high by chance.

Offsets are those of b's top-left pixel in a's pixel frame: pixel (u, v) of b
shows the same floor as pixel (u + dx, v + dy) of a.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ...errors import UserError
from ..core._features import as_feature
from ..core._peaks import find_peak
from ..core._scores import correlate, fft_shape, phase_correlation_surface, spectrum

SCORES = ("schwartz", "phase")

#: Width (px) over which phase correlation fades each picture out towards the edge of its area.
PHASE_TAPER_PX = 5.0


@dataclass(frozen=True)
class PairMatch:
    """The measured offset of picture b relative to picture a.

    Attributes
    ----------
    dx, dy : float
        Sub-pixel position of b's top-left pixel in a's pixel frame.
    score : float
        The score at the best offset (Schwartz score in [0, 1], or the
        phase-correlation peak); 0 when nothing could be scored.
    second : float
        Score of the next distinct peak in the search window.
    overlap_px : int
        Number of pixels both pictures cover at the best offset.
    at_edge : bool
        The best offset lies on the border of the search window, so the true
        one may lie outside it (widen the search).
    """

    dx: float
    dy: float
    score: float
    second: float
    overlap_px: int
    at_edge: bool

    def to_dict(self) -> dict:
        """JSON-serialisable form for mosaic reports."""
        return {"dx": round(self.dx, 3), "dy": round(self.dy, 3), "score": round(self.score, 6),
                "second": round(self.second, 6), "overlap_px": self.overlap_px, "at_edge": self.at_edge}


def _two(value, name: str) -> tuple[int, int]:
    sx, sy = (value, value) if np.isscalar(value) else tuple(value)
    if int(sx) != sx or int(sy) != sy or sx < 0 or sy < 0:
        raise UserError(f"{name}={value}: need whole numbers of pixels >= 0")
    return int(sx), int(sy)


def _padded_crop(image: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """``image[y0:y1, x0:x1]`` with zeros where the rectangle leaves the image."""
    out = np.zeros((y1 - y0, x1 - x0), image.dtype)
    h, w = image.shape
    sx0, sy0, sx1, sy1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = image[sy0:sy1, sx0:sx1]
    return out


class _Correlator:
    """Cross-correlations of one canvas and one template at every placement, by FFT at the canvas size.

    ``correlate(x, y)`` is ``Σ x[v+i, u+j] · conj(y[v, u])`` for every placement
    (i, j) of the template inside the canvas; circular FFTs at (at least) the
    canvas size do not wrap for those placements. Float64 throughout: the
    scores of positive-valued features (normalized gray) differ only in the
    fourth decimal.
    """

    def __init__(self, canvas_shape: tuple[int, int], template_shape: tuple[int, int]):
        self.shape = fft_shape(canvas_shape)
        self.out = (canvas_shape[0] - template_shape[0] + 1, canvas_shape[1] - template_shape[1] + 1)

    def spectrum(self, image: np.ndarray) -> np.ndarray:
        return spectrum(image, self.shape)

    def __call__(self, canvas_spectrum: np.ndarray, template_spectrum: np.ndarray, *, real: bool) -> np.ndarray:
        return correlate(canvas_spectrum, template_spectrum, self.shape, self.out, real=real)


def _masked_schwartz(corr: _Correlator, canvas: np.ndarray, cmask_spectrum: np.ndarray,
                     cmask: np.ndarray, template: np.ndarray, tmask_spectrum: np.ndarray,
                     tmask: np.ndarray) -> np.ndarray:
    """Eq. 4.11 over the common area of every placement: ``|<a,b>| / (‖a‖ ‖b‖)``."""
    kind = np.complex128 if np.iscomplexobj(canvas) or np.iscomplexobj(template) else np.float64
    a, b = canvas.astype(kind) * cmask, template.astype(kind) * tmask
    num = np.abs(corr(corr.spectrum(a), corr.spectrum(b), real=kind is np.float64))
    energy_a = corr(corr.spectrum(np.abs(a) ** 2), tmask_spectrum, real=True)
    energy_b = corr(cmask_spectrum, corr.spectrum(np.abs(b) ** 2), real=True)
    den = np.sqrt(np.maximum(energy_a, 0.0) * np.maximum(energy_b, 0.0))
    out = np.zeros(num.shape)
    # FFT round-off leaves ~1e-12 relative noise where the true energy is 0.
    ok = den > 1e-9 * max(float(den.max(initial=0.0)), 1e-300)
    out[ok] = num[ok] / den[ok]
    return np.clip(out, 0.0, 1.0)


def _taper(mask: np.ndarray, width: float) -> np.ndarray:
    """Weight rising from 0 at the edge of the covered area to 1 at ``width`` px inside (raised cosine)."""
    padded = np.pad((mask > 0).astype(np.uint8), 1)
    inside = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]
    ramp = np.clip(inside / width, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * ramp)


def _phase_surface(canvas: np.ndarray, cmask: np.ndarray, template: np.ndarray,
                   tmask: np.ndarray) -> np.ndarray:
    """Kuglin–Hines surface of the two pictures, each zero-mean and tapered inside its own area.

    Phase correlation weighs every frequency equally, so the straight edges
    where a picture's covered area ends would correlate with each other (a
    false peak where the borders line up). Tapering each picture to 0 towards
    those edges, after removing its mean, leaves only the texture to vote.
    """
    def prepare(values, mask):
        inside = mask > 0
        centred = np.zeros_like(values)
        if inside.any():
            centred[inside] = values[inside] - values[inside].mean()
        return centred * _taper(mask, PHASE_TAPER_PX)

    return phase_correlation_surface(prepare(canvas, cmask), prepare(template, tmask),
                                     taper=False).astype(np.float64)


def register_pair(feat_a: np.ndarray, feat_b: np.ndarray, nominal_offset_px: tuple[float, float],
                  search_px, *, score: str = "schwartz", mask_a: np.ndarray | None = None,
                  mask_b: np.ndarray | None = None, min_overlap: float = 0.5) -> PairMatch:
    """Find the offset of picture b relative to picture a near a nominal offset.

    Parameters
    ----------
    feat_a, feat_b : ndarray
        Feature images (float or complex, 2-D) of the two pictures.
    nominal_offset_px : (float, float)
        Expected ``(dx, dy)`` of b's top-left pixel in a's pixel frame (from
        the survey plan); rounded to whole pixels for the search.
    search_px : int or (int, int)
        Half-width of the searched offsets around the nominal one, in x and y.
    score : {"schwartz", "phase"}
        Schwartz score of the common area (thesis eq. 4.11) or phase
        correlation (Kuglin–Hines).
    mask_a, mask_b : ndarray of bool, optional
        Pixels that hold picture content (e.g. a mosaic's coverage); all by
        default.
    min_overlap : float, optional
        Smallest common area considered, as a fraction of the common area at
        the nominal offset.

    Returns
    -------
    PairMatch
        The best offset; at the nominal offset with ``score`` 0 when no offset
        could be scored (featureless pictures).

    Raises
    ------
    UserError
        When the pictures do not overlap at the nominal offset (the survey
        plan's steps are larger than the frames) or an option is invalid.
    """
    if score not in SCORES:
        raise UserError(f"pair score {score!r}: choose one of {', '.join(SCORES)}")
    if not 0.0 < min_overlap <= 1.0:
        raise UserError(f"min_overlap={min_overlap}: need a fraction in (0, 1]")
    a, ma = _picture(feat_a, mask_a, "picture a")
    b, mb = _picture(feat_b, mask_b, "picture b")
    sx, sy = _two(search_px, "search_px")
    ndx, ndy = (int(round(float(v))) for v in nominal_offset_px)
    canvas, cmask, template, tmask = _search_window(a, ma, b, mb, (ndx, ndy), (sx, sy))
    # Grid index (i, j) is the offset (ndx - sx + j, ndy - sy + i).
    corr = _Correlator(canvas.shape, template.shape)
    cmask_spectrum, tmask_spectrum = corr.spectrum(cmask), corr.spectrum(tmask)
    overlap = np.rint(corr(cmask_spectrum, tmask_spectrum, real=True)).astype(np.int64)
    usable = (overlap > 0) & (overlap >= min_overlap * overlap[sy, sx])
    grid = (_masked_schwartz(corr, canvas, cmask_spectrum, cmask, template, tmask_spectrum, tmask)
            if score == "schwartz" else _phase_surface(canvas, cmask, template, tmask))
    if not usable.any() or not np.isfinite(grid[usable]).any() or grid[usable].max() <= 0:
        return PairMatch(float(ndx), float(ndy), 0.0, 0.0, int(overlap[sy, sx]), False)
    floor_value = min(0.0, float(grid[usable].min()))
    peak = find_peak(np.where(usable & np.isfinite(grid), grid, floor_value).astype(np.float32))
    at_edge = (sx > 0 and peak.ix in (0, 2 * sx)) or (sy > 0 and peak.iy in (0, 2 * sy))
    return PairMatch(dx=float(ndx - sx + peak.x), dy=float(ndy - sy + peak.y), score=float(peak.score),
                     second=float(peak.second), overlap_px=int(overlap[peak.iy, peak.ix]),
                     at_edge=bool(at_edge))


def _picture(feat: np.ndarray, mask: np.ndarray | None, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A pair's picture as a feature image and its content mask as float64 (all ones without one)."""
    picture = as_feature(feat, name=name)
    weights = np.ones(picture.shape, np.float64) if mask is None else np.asarray(mask, np.float64)
    if weights.shape != picture.shape:
        raise ValueError("register_pair: each mask must have its picture's shape")
    return picture, weights


def _search_window(a: np.ndarray, ma: np.ndarray, b: np.ndarray, mb: np.ndarray, nominal: tuple[int, int],
                   search: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The part of b that meets a at some searched offset (template and its mask), and a's pixels under
    it, zero-padded (canvas and its mask); a one-line error when they do not overlap at the nominal offset."""
    (ndx, ndy), (sx, sy) = nominal, search
    (ha, wa), (hb, wb) = a.shape, b.shape
    # Common area at the nominal offset, in a's pixels.
    x0, x1 = max(0, ndx), min(wa, ndx + wb)
    y0, y1 = max(0, ndy), min(ha, ndy + hb)
    if x1 <= x0 or y1 <= y0:
        raise UserError(f"pictures of {ha}×{wa} and {hb}×{wb} px do not overlap at the nominal offset "
                        f"({ndx}, {ndy}) px; check the survey plan's steps and mm_per_px")
    tx0, tx1 = max(0, x0 - sx - ndx), min(wb, x1 + sx - ndx)
    ty0, ty1 = max(0, y0 - sy - ndy), min(hb, y1 + sy - ndy)
    box = (ndx + tx0 - sx, ndy + ty0 - sy, ndx + tx1 + sx, ndy + ty1 + sy)
    return _padded_crop(a, *box), _padded_crop(ma, *box), b[ty0:ty1, tx0:tx1], mb[ty0:ty1, tx0:tx1]
