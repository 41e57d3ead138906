"""Match scores of a template at every placement over a map (thesis Section 4.2.1).

The Schwartz score (eq. 4.11) of template ``t`` at the top-left placement
(r, c) of map ``I`` is ``|Σ conj(t)·I[r:r+h, c:c+w]| / (‖t‖·‖I window‖)``: the
cosine of the angle between the two patches seen as vectors, 1 exactly when
the window is a (complex) multiple of the template. All placements come from
one FFT cross-correlation and the running sums of the map's energy, in
float32/complex64. The phase-correlation surface (Kuglin–Hines) is here too,
as the classic alternative; the peaks of a surface are :mod:`methods.core._peaks`.

The building blocks (:func:`fft_shape`, :func:`energy_integral`,
:func:`window_energy`, :func:`box_energies`, :func:`inverse_norms`,
:func:`spectrum`, :func:`correlate`, :func:`normalize_scores`) are importable
so :mod:`methods.core._search` can reuse a map's spectrum and energy across queries
and score stacks of blocks in one call.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.fft as sfft

from ..._parallel import fft_threads
from ...errors import UserError
from ._features import as_feature

__all__ = ["phase_correlation_surface", "schwartz_scores"]

#: FFTs with at least this many points use every core; smaller ones run faster on one thread.
_PARALLEL_FFT_POINTS = 1 << 17

#: A window whose energy is below this fraction of the map's mean window energy scores 0: its
#: score would be float32 rounding noise divided by a near-zero norm (e.g. empty mosaic canvas).
ENERGY_FLOOR = 1e-4


def fft_workers(shape) -> int:
    """Threads for an FFT of ``shape``: the cap of :func:`~groundmap._parallel.set_fft_threads` for
    large ones, one for small ones (where a thread pool costs more than it brings)."""
    return fft_threads() if shape[0] * shape[1] >= _PARALLEL_FFT_POINTS else 1


def fft_shape(shape) -> tuple[int, int]:
    """A fast FFT size at least ``shape`` in each axis (``scipy.fft.next_fast_len``)."""
    return tuple(sfft.next_fast_len(int(n), real=True) for n in shape)


def _pairs(image: np.ndarray) -> np.ndarray:
    """A complex64 image as OpenCV's two-channel float32 image (a view, also of a slice of a map)."""
    return image.view(np.float32).reshape(*image.shape, 2)


def _complex(pairs: np.ndarray) -> np.ndarray:
    """OpenCV's two-channel float32 result as complex64 (a view)."""
    return pairs.view(np.complex64)[..., 0]


def _dft(image: np.ndarray, shape) -> np.ndarray:
    """Spectrum of a complex64 image zero-padded to ``shape`` by ``cv2.dft``.

    OpenCV's complex DFT is about twice as fast as ``scipy.fft`` at these
    sizes (its ``nonzeroRows`` shortcut for padded templates is slower, not
    faster, and is not used).
    """
    h, w = image.shape
    pairs = _pairs(image)
    if (h, w) != tuple(shape):   # a block of the map as large as the FFT is transformed in place
        pairs = cv2.copyMakeBorder(pairs, 0, shape[0] - h, 0, shape[1] - w, cv2.BORDER_CONSTANT, value=0)
    return _complex(cv2.dft(pairs, flags=cv2.DFT_COMPLEX_OUTPUT))


def spectrum(image: np.ndarray, shape) -> np.ndarray:
    """2-D spectrum of ``image`` zero-padded to ``shape``, over the last two axes.

    Real input gives the half spectrum (``scipy.fft.rfft2``), complex the full
    one (``cv2.dft`` for complex64, about twice as fast as ``scipy.fft``
    here). An image at most half as tall as ``shape`` (a template) is
    transformed row by row first (``scipy.fft``), so the zero rows it is
    padded with cost nothing. A stack ``(K, h, w)`` of equal-size blocks
    gives a stack of spectra.
    """
    small = 2 * image.shape[-2] <= shape[0]
    if image.dtype == np.complex64 and not small:
        if image.ndim == 3:
            return np.stack([_dft(block, shape) for block in image])
        return _dft(image, shape)
    workers = fft_workers(shape)
    real = image.dtype.kind == "f"
    if not small:
        transform = sfft.rfft2 if real else sfft.fft2
        return transform(image, s=shape, axes=(-2, -1), workers=workers)
    rows = (sfft.rfft if real else sfft.fft)(image, n=shape[1], axis=-1, workers=workers)
    return sfft.fft(rows, n=shape[0], axis=-2, workers=workers, overwrite_x=True)


def _correlate_pairs(map_spectrum: np.ndarray, template_spectrum: np.ndarray, out_shape) -> np.ndarray:
    """The product with the conjugated template (NumPy: faster than ``cv2.mulSpectrums``), ``cv2.idft``."""
    product = np.conjugate(template_spectrum)
    product *= map_spectrum
    corr = cv2.idft(_pairs(product), flags=cv2.DFT_SCALE | cv2.DFT_COMPLEX_OUTPUT)
    return _complex(corr)[:out_shape[0], :out_shape[1]]


def correlate(map_spectrum: np.ndarray, template_spectrum: np.ndarray, shape, out_shape, *,
              real: bool) -> np.ndarray:
    """Cross-correlation ``Σ conj(t)·I[r+i, c+j]`` for placements ``[0:out_shape]``.

    Parameters
    ----------
    map_spectrum, template_spectrum : ndarray
        :func:`spectrum` of the map (or of a stack of map blocks, one
        correlation per block) and of the template at ``shape``.
    shape : (int, int)
        The FFT size; at least the map's size so valid placements do not wrap.
    out_shape : (int, int)
        How many placements to return (rows, columns).
    real : bool
        Both inputs were real (half spectra).

    Returns
    -------
    ndarray
        float32 when ``real``, complex64 otherwise (complex128 for
        complex128 spectra); a stack for a stack.
    """
    if not real and map_spectrum.dtype == template_spectrum.dtype == np.complex64:
        if map_spectrum.ndim == 3:
            return np.stack([_correlate_pairs(block, template_spectrum, out_shape) for block in map_spectrum])
        return _correlate_pairs(map_spectrum, template_spectrum, out_shape)
    product = np.conjugate(template_spectrum)
    if product.shape == map_spectrum.shape:
        product *= map_spectrum
    else:   # a stack of blocks against one template
        product = np.multiply(product, map_spectrum)
    workers = fft_workers(shape)
    if real:
        corr = sfft.irfft2(product, s=shape, workers=workers, overwrite_x=True)
    else:
        corr = sfft.ifft2(product, workers=workers, overwrite_x=True)
    return corr[..., :out_shape[0], :out_shape[1]]


def _energy(image: np.ndarray) -> np.ndarray:
    """``|image|²`` per pixel, float32."""
    energy = image.real * image.real
    if image.dtype.kind == "c":
        energy += image.imag * image.imag
    return np.ascontiguousarray(energy, dtype=np.float32)


def energy_integral(image: np.ndarray) -> np.ndarray:
    """Integral image (H+1)×(W+1), float64, of ``|image|²``: window energies in four look-ups."""
    return cv2.integral(_energy(image), sdepth=cv2.CV_64F)


def window_energy(integral: np.ndarray, size, origin=(0, 0), count=None) -> np.ndarray:
    """Energy ``Σ|I|²`` of every h×w window with top-left in a block of placements.

    Parameters
    ----------
    integral : ndarray
        :func:`energy_integral` of the map.
    size : (int, int)
        Window ``(h, w)``.
    origin : (int, int), optional
        First placement ``(row, column)``.
    count : (int, int), optional
        Number of placements ``(rows, columns)``; default all valid ones from ``origin``.

    Returns
    -------
    ndarray of float64, shape ``count``
    """
    h, w = size
    y0, x0 = origin
    if count is None:
        count = (integral.shape[0] - h - y0, integral.shape[1] - w - x0)
    ny, nx = count
    s = integral
    out = s[y0 + h:y0 + h + ny, x0 + w:x0 + w + nx] - s[y0:y0 + ny, x0 + w:x0 + w + nx]
    out -= s[y0 + h:y0 + h + ny, x0:x0 + nx]
    out += s[y0:y0 + ny, x0:x0 + nx]
    return out


def box_energies(integral: np.ndarray, size, origins: np.ndarray, count) -> np.ndarray:
    """:func:`window_energy` of several equal blocks of placements at once.

    Parameters
    ----------
    integral : ndarray
        :func:`energy_integral` of the map.
    size : (int, int)
        Window ``(h, w)``.
    origins : (K, 2) int array
        First placement ``(row, column)`` of each block.
    count : (int, int)
        Placements per block ``(rows, columns)``.

    Returns
    -------
    ndarray of float64, shape ``(K, *count)``
    """
    h, w = size
    ys = origins[:, 0, None] + np.arange(count[0])   # (K, rows)
    xs = origins[:, 1, None] + np.arange(count[1])   # (K, columns)
    top, bottom = ys[:, :, None], ys[:, :, None] + h
    left, right = xs[:, None, :], xs[:, None, :] + w
    s = integral
    return s[bottom, right] - s[top, right] - s[bottom, left] + s[top, left]


def inverse_norms(window_energies: np.ndarray, floor: float) -> np.ndarray:
    """``1/‖I window‖`` as float32, 0 for windows with energy ≤ ``floor``.

    The floor keeps empty windows (e.g. uncovered mosaic canvas) at score 0
    instead of NaN or float32 rounding noise divided by a near-zero norm.
    """
    valid = window_energies > floor
    out = np.sqrt(np.maximum(window_energies, floor), dtype=np.float32)
    np.divide(np.float32(1.0), out, out=out, where=valid)
    out[~valid] = 0.0
    return out


def normalize_scores(corr: np.ndarray, template_energy: float, inv_norms: np.ndarray) -> np.ndarray:
    """Schwartz scores ``|corr| / (‖t‖·‖I window‖)`` as float32 clipped to [0, 1].

    ``inv_norms`` comes from :func:`inverse_norms`; a zero template scores 0
    everywhere.
    """
    if template_energy <= 0.0:
        return np.zeros(corr.shape, np.float32)
    out = np.abs(corr).astype(np.float32, copy=False)
    out *= inv_norms
    out *= np.float32(1.0 / np.sqrt(template_energy))
    return np.minimum(out, 1.0, out=out)   # both factors are ≥ 0: only rounding can pass 1


def template_energy(template: np.ndarray) -> float:
    """``‖t‖²`` of a 2-D template (row sums in the template's precision, then float64)."""
    return float(np.vecdot(template, template).real.sum(dtype=np.float64))


def check_template(image: np.ndarray, template: np.ndarray) -> None:
    """Refuse a template that does not fit inside the map."""
    (big_h, big_w), (h, w) = image.shape, template.shape
    if h > big_h or w > big_w:
        raise UserError(f"template: {h}×{w} px is larger than the map ({big_h}×{big_w} px); "
                        "crop the template or search a larger map")


def energy_floor(integral: np.ndarray, size) -> float:
    """Window energy below which a placement scores 0 (see :data:`ENERGY_FLOOR`)."""
    mean_pixel_energy = integral[-1, -1] / ((integral.shape[0] - 1) * (integral.shape[1] - 1))
    return float(ENERGY_FLOOR * mean_pixel_energy * size[0] * size[1])


def schwartz_scores(image, template) -> np.ndarray:
    """Schwartz matching score (eq. 4.11) of ``template`` at every placement in ``image``.

    Parameters
    ----------
    image : (H, W) ndarray
        Map feature image, real or complex.
    template : (h, w) ndarray
        Template of the same kind of feature, ``h ≤ H`` and ``w ≤ W``. If
        either input is complex both are treated as complex; the template is
        the conjugated side of the scalar product (eq. 4.10).

    Returns
    -------
    ndarray of float32, shape (H − h + 1, W − w + 1)
        Score of the top-left placement (row, column), in [0, 1]. Windows
        without energy and a zero template score 0.

    Raises
    ------
    UserError
        Invalid arrays (see :func:`methods.core._features.as_feature`) or a template
        larger than the image.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> image = rng.standard_normal((40, 50)).astype(np.float32)
    >>> q = schwartz_scores(image, 3 * image[10:20, 5:25])
    >>> np.unravel_index(q.argmax(), q.shape), round(float(q.max()), 4)
    ((np.int64(10), np.int64(5)), 1.0)
    """
    image = as_feature(image, name="map")
    template = as_feature(template, name="template")
    check_template(image, template)
    if image.dtype.kind == "c" or template.dtype.kind == "c":
        image, template = image.astype(np.complex64, copy=False), template.astype(np.complex64, copy=False)
    size = template.shape
    out_shape = (image.shape[0] - size[0] + 1, image.shape[1] - size[1] + 1)
    shape = fft_shape(image.shape)
    corr = correlate(spectrum(image, shape), spectrum(template, shape), shape, out_shape,
                     real=template.dtype.kind == "f")
    integral = energy_integral(image)
    norms = inverse_norms(window_energy(integral, size), energy_floor(integral, size))
    return normalize_scores(corr, template_energy(template), norms)


def hann_window(shape) -> np.ndarray:
    """Separable Hann window of ``shape`` (float32): fades a template to 0 at its border."""
    return np.outer(np.hanning(shape[0]), np.hanning(shape[1])).astype(np.float32)


def whiten(product: np.ndarray) -> np.ndarray:
    """Keep only the phase of a cross-power spectrum; DC and empty bins become 0."""
    magnitude = np.abs(product)
    tiny = np.float32(1e-6) * np.float32(magnitude.max() if magnitude.size else 0.0)
    np.divide(product, magnitude, out=product, where=magnitude > tiny)
    product[magnitude <= tiny] = 0
    product[0, 0] = 0
    return product


def phase_correlation_surface(image, template, *, taper: bool = True) -> np.ndarray:
    """Phase-correlation surface of a small template over a map, per top-left placement.

    The map and the zero-padded, mean-free template are transformed at one
    fast size; their cross-power spectrum keeps only its phase, so every
    frequency votes equally and the true placement shows as a sharp peak.
    Whitening also amplifies the template's cut edges; the Hann ``taper``
    fades the template to 0 at its border so those edges do not outvote a
    smooth texture (without it, small crops of smooth textures are lost).

    Parameters
    ----------
    image : (H, W) ndarray
        Map feature image, real or complex.
    template : (h, w) ndarray
        Template, ``h ≤ H`` and ``w ≤ W``.
    taper : bool, optional
        Hann-window the mean-free template (default). Turn it off when the
        caller has already tapered the template.

    Returns
    -------
    ndarray of float32, shape (H − h + 1, W − w + 1)
        Real part of the inverse transform, clipped at 0; its peak height is
        far below 1 when the template is much smaller than the map, so
        compare peaks by their ratio rather than by an absolute threshold.
    """
    image = as_feature(image, name="map")
    template = as_feature(template, name="template")
    check_template(image, template)
    if image.dtype.kind == "c" or template.dtype.kind == "c":
        image, template = image.astype(np.complex64, copy=False), template.astype(np.complex64, copy=False)
    shape = fft_shape(image.shape)
    out_shape = (image.shape[0] - template.shape[0] + 1, image.shape[1] - template.shape[1] + 1)
    centred = template - template.mean()
    if taper:
        centred *= hann_window(template.shape)
    product = whiten(spectrum(image, shape) * np.conj(spectrum(centred, shape)))
    if image.dtype.kind == "f":
        surface = sfft.irfft2(product, s=shape, workers=fft_workers(shape))
    else:
        surface = sfft.ifft2(product, workers=fft_workers(shape)).real
    return np.maximum(surface[:out_shape[0], :out_shape[1]], 0.0).astype(np.float32)
