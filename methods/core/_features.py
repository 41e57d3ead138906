"""Per-pixel features of floor pictures (thesis Sections 4.1 and 4.2.2).

Every map type of the thesis matches a different image of the same floor:
gray values normalized to a common mean and variance (eqs. 4.4–4.6), the
LoG-enhanced gray image (eq. 4.3 and the 5×5 kernel H of Section 4.3.1), or
the orientation tensor I20 of the linear-symmetry algorithm (eqs. 4.18–4.21)
as its angle or divided by I11. All functions here are plain, deterministic
and work in float32 (complex64 for I20): the I20 ratio of a 240×320 frame is
five separable filters and a few products, about a millisecond on the
project's 2-core machine (a quarter of that for a 120×160 crop), a large part
of a tracked frame's cost.

Image axes: x is the column (to the right), y the row (down); angles are
measured from +x towards +y.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from ...errors import UserError

__all__ = ["as_feature", "i20_angle", "i20_ratio", "log_enhance", "log_kernel", "normalize_gray",
           "orientation_tensor", "to_gray"]


def _describe(image) -> str:
    return f"{image.dtype} array of shape {image.shape}"


def _all_finite(values: np.ndarray) -> bool:
    """True when no value is NaN or inf (a complex image is checked as its float pairs: faster)."""
    if values.dtype.kind == "c" and values.flags.c_contiguous:
        values = values.view(values.real.dtype)
    return bool(np.isfinite(values).all())


def as_feature(image, *, name: str = "image", allow_complex: bool = True) -> np.ndarray:
    """Check a 2-D feature image and return it as contiguous float32 or complex64.

    Parameters
    ----------
    image : ndarray
        Real or complex 2-D array with finite values.
    name : str, optional
        How the error messages call the input ("map", "template", ...).
    allow_complex : bool, optional
        Refuse complex input when False.

    Returns
    -------
    ndarray
        ``float32`` for real input, ``complex64`` for complex input.

    Raises
    ------
    UserError
        Not an ndarray, not 2-D, empty, bool/object dtype, or NaN/inf values.
    """
    if not isinstance(image, np.ndarray):
        raise UserError(f"{name}: expected a numpy array, got {type(image).__name__}; "
                        "pass the image as an ndarray (e.g. from cv2.imread)")
    if image.ndim != 2:
        raise UserError(f"{name}: expected a 2-D (H×W) image, got {_describe(image)}; "
                        "convert colour pictures with features.to_gray first")
    if image.size == 0:
        raise UserError(f"{name}: image is empty ({_describe(image)}); pass a picture with pixels")
    kind = image.dtype.kind
    if kind == "c" and allow_complex:
        out = np.ascontiguousarray(image, dtype=np.complex64)
    elif kind in "uif":
        out = np.ascontiguousarray(image, dtype=np.float32)
    else:
        allowed = "integer, float or complex" if allow_complex else "integer or float"
        raise UserError(f"{name}: unsupported dtype {image.dtype}; pass {allowed} pixel values")
    if kind in "fc" and not _all_finite(out):
        raise UserError(f"{name}: image contains NaN or inf values; replace them (e.g. with 0) "
                        "before computing features")
    return out


def to_gray(image) -> np.ndarray:
    """Gray values of a picture as float32, in the input's own units.

    Parameters
    ----------
    image : ndarray
        H×W or H×W×1 gray, or H×W×3 BGR (OpenCV's channel order), with
        integer (uint8, uint16, ...) or float values.

    Returns
    -------
    ndarray of float32, shape (H, W)
        Colour is converted with OpenCV's weights 0.299 R + 0.587 G + 0.114 B;
        values are not rescaled (uint8 stays in 0–255).

    Raises
    ------
    UserError
        Not an ndarray, wrong number of dimensions or channels, empty, a bool,
        complex or object dtype, or NaN/inf values.
    """
    if not isinstance(image, np.ndarray):
        raise UserError(f"image: expected a numpy array, got {type(image).__name__}; "
                        "pass the picture as an ndarray (e.g. from cv2.imread)")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3 and image.shape[2] == 3:
        if image.size == 0:
            raise UserError(f"image: picture is empty ({_describe(image)}); pass a picture with pixels")
        if image.dtype.kind not in "uif":
            raise UserError(f"image: unsupported dtype {image.dtype}; pass integer or float pixel values")
        bgr = np.ascontiguousarray(image, dtype=np.float32)
        if image.dtype.kind == "f" and not _all_finite(bgr):
            raise UserError("image: picture contains NaN or inf values; replace them before use")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    if image.ndim != 2:
        raise UserError(f"image: expected H×W gray or H×W×3 BGR, got {_describe(image)}; "
                        "drop the alpha channel or convert the picture to BGR")
    return as_feature(image, allow_complex=False)


def normalize_gray(gray, *, mean: float = 128.0, std: float = 48.0) -> np.ndarray:
    """Map gray values to a common mean and standard deviation (eqs. 4.4–4.6).

    With the image's own mean μ and standard deviation σ, ``a = std / σ`` and
    ``b = mean − a·μ``; the output is ``a·gray + b``. This removes the
    brightness and contrast differences between pictures taken on different
    days before they are mosaiced or matched.

    Parameters
    ----------
    gray : ndarray
        H×W gray image.
    mean, std : float, optional
        The common target mean and standard deviation (``std`` > 0).

    Returns
    -------
    ndarray of float32
        The normalized image. A constant image (σ = 0) becomes all ``mean``.
    """
    if not (np.isfinite(mean) and np.isfinite(std) and std > 0):
        raise UserError(f"normalize_gray: target mean={mean}, std={std}; need finite values and std > 0")
    g = as_feature(gray, name="gray", allow_complex=False)
    mu = float(g.mean(dtype=np.float64))
    sigma = float(g.std(dtype=np.float64))
    if sigma <= 1e-6 * max(abs(mu), 1.0):
        return np.full(g.shape, mean, np.float32)
    a = std / sigma
    return (g * np.float32(a) + np.float32(mean - a * mu)).astype(np.float32, copy=False)


def log_kernel(*, sigma: float = 0.25, size: int = 5) -> np.ndarray:
    """The Laplacian-of-Gaussian kernel of eq. 4.3 with the thesis's normalization.

    ``h = A_LoG·exp(−r²/2σ²)`` with ``A_LoG = 1/Σexp`` (unit sum), then
    ``h·(r² − 2σ²)/σ⁴`` shifted by ``B_LoG`` so the kernel sums to zero (a
    flat area gives 0). This is MATLAB's ``fspecial('log', size, sigma)``;
    the defaults give the thesis's H (centre −30.6908, 4-neighbours 1.3413,
    others 1.2663).

    Parameters
    ----------
    sigma : float, optional
        Standard deviation in pixels (thesis: 0.25, chosen empirically).
    size : int, optional
        Odd side length (thesis: 5, no visible difference to 7).

    Returns
    -------
    ndarray of float64, shape (size, size)
    """
    if not (np.isfinite(sigma) and sigma > 0):
        raise UserError(f"log_kernel: sigma={sigma}; need a positive number of pixels (thesis: 0.25)")
    if int(size) != size or size < 3 or size % 2 == 0:
        raise UserError(f"log_kernel: size={size}; need an odd integer ≥ 3 (thesis: 5)")
    r = np.arange(size) - (size - 1) / 2.0
    r2 = r[:, None] ** 2 + r[None, :] ** 2
    h = np.exp(-r2 / (2.0 * sigma ** 2))
    h /= h.sum()
    h1 = h * (r2 - 2.0 * sigma ** 2) / sigma ** 4
    return h1 - h1.sum() / h1.size


def log_enhance(gray, *, sigma: float = 0.25, size: int = 5) -> np.ndarray:
    """Enhance the floor texture with the LoG kernel (thesis Section 4.1.1).

    Parameters
    ----------
    gray : ndarray
        H×W gray image.
    sigma, size : optional
        Kernel parameters, see :func:`log_kernel`.

    Returns
    -------
    ndarray of float32
        The filtered image (borders reflected, as MATLAB's ``'symmetric'``).
    """
    g = as_feature(gray, name="gray", allow_complex=False)
    return cv2.filter2D(g, cv2.CV_32F, log_kernel(sigma=sigma, size=size).astype(np.float32),
                        borderType=cv2.BORDER_REFLECT)


@functools.lru_cache(maxsize=16)
def _gaussian_kernels(sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """1-D Gaussian (unit sum) and its derivative (unit response to a unit ramp), radius ⌈3σ⌉.

    Cached: every frame of a run uses the same scales (the arrays are read-only).
    """
    radius = max(1, int(np.ceil(3.0 * sigma)))
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    g = np.exp(-x ** 2 / (2.0 * sigma ** 2))
    g /= g.sum()
    d = x * g
    d /= (x * d).sum()  # cv2 filters correlate: Σ d(j)·f(x+j) = slope of a ramp f
    g, d = g.astype(np.float32), d.astype(np.float32)
    g.flags.writeable = d.flags.writeable = False
    return g, d


def _check_sigmas(sigma1: float, sigma2: float) -> None:
    if not (np.isfinite(sigma1) and np.isfinite(sigma2) and 0 < sigma1 < sigma2):
        raise UserError(f"orientation tensor: sigma1={sigma1}, sigma2={sigma2}; need 0 < sigma1 < sigma2 "
                        "(derivative scale below averaging scale, thesis eq. 4.21)")


def _tensor_planes(g: np.ndarray, sigma1: float, sigma2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re I20, Im I20 and I11 of a checked float32 gray image, as three float32 planes.

    Five separable float32 filters and a few products, nothing else: a
    tracked frame's features are most of its cost.
    """
    g = g - np.float32(cv2.mean(g)[0])  # derivatives ignore the mean; less float32 rounding (a double sum)
    g1, d1 = _gaussian_kernels(float(sigma1))
    g2, _ = _gaussian_kernels(float(sigma2))
    border = cv2.BORDER_REFLECT
    fx = cv2.sepFilter2D(g, cv2.CV_32F, d1, g1, borderType=border)
    fy = cv2.sepFilter2D(g, cv2.CV_32F, g1, d1, borderType=border)
    fxx, fyy = fx * fx, fy * fy
    fx *= fy   # fx·fy; the factor 2 of Im I20 goes into the (exactly doubled) kernel below
    re = cv2.sepFilter2D(fxx - fyy, cv2.CV_32F, g2, g2, borderType=border)
    im = cv2.sepFilter2D(fx, cv2.CV_32F, g2 * np.float32(2.0), g2, borderType=border)
    fxx += fyy
    i11 = cv2.sepFilter2D(fxx, cv2.CV_32F, g2, g2, borderType=border)
    return re, im, np.maximum(i11, 0.0, out=i11)


def orientation_tensor(gray, *, sigma1: float = 1.0, sigma2: float = 2.5) -> tuple[np.ndarray, np.ndarray]:
    """The complex orientation tensor I20 and the gradient energy I11 (eqs. 4.18–4.21).

    Gaussian-derivative filters of scale ``sigma1`` give f_x and f_y
    (separable, eqs. 4.18–4.19); the complex image ``(f_x + i·f_y)²``
    (eq. 4.20) is averaged with a Gaussian of scale ``sigma2`` into I20
    (eq. 4.21), and ``|∇f|² = f_x² + f_y²`` likewise into I11. ``arg I20`` is
    twice the dominant gradient direction of the neighbourhood and
    ``|I20| ≤ I11``, with equality for a perfectly linearly symmetric patch.

    The thesis does not state its scales. The defaults are ours:
    ``sigma1 = 1`` px resolves the finest grain of the floor at 1.25 mm/px,
    and ``sigma2 = 2.5`` px (≈ 15 px footprint) averages enough gradients for
    a stable orientation while keeping the map sharp enough to locate a crop
    to a pixel.

    Parameters
    ----------
    gray : ndarray
        H×W gray image.
    sigma1 : float, optional
        Derivative scale in pixels.
    sigma2 : float, optional
        Averaging scale in pixels, larger than ``sigma1``.

    Returns
    -------
    i20 : ndarray of complex64, shape (H, W)
    i11 : ndarray of float32, shape (H, W)
        Non-negative.
    """
    _check_sigmas(sigma1, sigma2)
    re, im, i11 = _tensor_planes(as_feature(gray, name="gray", allow_complex=False), sigma1, sigma2)
    i20 = np.empty(re.shape, np.complex64)
    i20.real, i20.imag = re, im
    return i20, i11


def i20_angle(gray, *, sigma1: float = 1.0, sigma2: float = 2.5) -> np.ndarray:
    """The real "angle image" ``arg I20`` in (−π, π] (thesis Section 4.3.2).

    Parameters
    ----------
    gray : ndarray
        H×W gray image.
    sigma1, sigma2 : float, optional
        Scales, see :func:`orientation_tensor`.

    Returns
    -------
    ndarray of float32
        Twice the local gradient direction; 0 where I20 is 0 (flat areas).
    """
    _check_sigmas(sigma1, sigma2)
    re, im, _ = _tensor_planes(as_feature(gray, name="gray", allow_complex=False), sigma1, sigma2)
    return np.arctan2(im, re)   # = np.angle(I20), without building the complex image


def i20_ratio(gray, *, sigma1: float = 1.0, sigma2: float = 2.5, eps: float = 1e-3) -> np.ndarray:
    """I20 divided by the gradient energy: orientation weighted by how linear it is.

    ``I20 / (I11 + eps·mean(I11))``: its magnitude is in [0, 1] (1 for a
    perfectly oriented patch), independent of the picture's contrast; the
    relative ``eps`` sends flat, noise-only areas to 0 instead of amplifying
    them. A floor at float32 rounding level of the picture's contrast keeps
    perfectly flat areas at 0 even with ``eps = 0``.

    Parameters
    ----------
    gray : ndarray
        H×W gray image.
    sigma1, sigma2 : float, optional
        Scales, see :func:`orientation_tensor`.
    eps : float, optional
        Regularisation, relative to the image's mean I11 (≥ 0).

    Returns
    -------
    ndarray of complex64
        All zeros for a constant image.
    """
    if not (np.isfinite(eps) and eps >= 0):
        raise UserError(f"i20_ratio: eps={eps}; need a finite number ≥ 0")
    _check_sigmas(sigma1, sigma2)
    g = as_feature(gray, name="gray", allow_complex=False)
    low, high, _, _ = cv2.minMaxLoc(g)
    contrast = high - low
    if contrast <= 0.0:
        return np.zeros(g.shape, np.complex64)
    re, im, i11 = _tensor_planes(g, sigma1, sigma2)
    i11 += np.float32(eps * cv2.mean(i11)[0] + (1e-5 * contrast) ** 2)   # the denominator
    out = np.empty(g.shape, np.complex64)
    out.real = np.divide(re, i11, out=re)   # the same values as complex I20 / real denominator
    out.imag = np.divide(im, i11, out=im)
    return out
