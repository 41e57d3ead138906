"""Small turns and scale changes between a query and the map (thesis Section 5.2.2).

The thesis's matching assumes the query is taken with the survey's axes and
scale; a robot that drifts off its line turns by a degree or two, and a
tilted camera changes the scale by a few percent. Two tools handle that:

- the orientation tensor turns with the image: if a query is turned by θ
  relative to the map, its ``arg I20`` (twice the local gradient direction)
  is the map's minus 2θ at corresponding pixels, so
  ``θ = ½·arg Σ I20_map · conj(I20_query)`` over the matching window is the
  yaw — one complex sum, no search (:func:`tensor_yaw`); and turning the
  query back only moves its feature pixels (:func:`turn_features`);
- for any feature, a small search over yaws (and scales) of a score such as
  the Schwartz score, refined to sub-step by a parabola
  (:func:`rotation_search`).

:func:`warp_view` turns and scales a picture about its centre the way a
camera at the same place would see the floor, so searching with
``warp_view(query, -yaw, 1 / scale)`` brings the query back to map axes.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import cv2
import numpy as np

from ...errors import UserError
from ..core._peaks import Peak


def warp_view(image: np.ndarray, yaw: float, scale: float = 1.0, *,
              interpolation: int = cv2.INTER_LANCZOS4) -> np.ndarray:
    """What a camera at the same centre sees when turned by ``yaw`` and ``scale`` times farther.

    Pixel ``q`` of the output shows the point ``c + scale·R(yaw)·(q − c)`` of
    the input (``c`` the image centre, x = column, y = row, angles from +x
    towards +y as everywhere in groundmap). Borders are reflected. Lanczos
    interpolation: bilinear blurs by an amount that varies with the sub-pixel
    phase, anisotropically, which turned the orientation of a weakly oriented
    floor by up to 0.25° in our tests.

    Parameters
    ----------
    image : ndarray
        Real H×W (or H×W×C) picture.
    yaw : float
        Rotation in radians.
    scale : float
        Floor size of an output pixel relative to an input pixel (> 0);
        above 1 the content appears smaller.
    interpolation : int
        OpenCV interpolation flag; bicubic is 4× cheaper and good enough
        where only a match score is wanted (:class:`methods.locate._robust.Locator`).

    Returns
    -------
    ndarray
        Same shape and dtype as ``image``.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise UserError(f"warp_view: scale={scale}; need a positive finite factor")
    if np.iscomplexobj(image):
        raise UserError("warp_view: turn the gray picture, then compute complex features from it")
    h, w = image.shape[:2]
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    cos, sin = np.cos(yaw) * scale, np.sin(yaw) * scale
    lin = np.array([[cos, -sin], [sin, cos]])
    m = np.hstack([lin, (c - lin @ c)[:, None]])
    return cv2.warpAffine(image, m, (w, h), flags=interpolation | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT_101)


def upright_view(image: np.ndarray, yaw: float, *, interpolation: int = cv2.INTER_CUBIC) -> np.ndarray:
    """A query turned by ``yaw`` (any angle) turned back into the map's axes: the largest rectangle of
    the query's shape, or of its shape turned by 90°, that lies inside the query.

    Output pixel ``p`` shows the query at ``c_q + R(−yaw)(p − c_p)`` (``c`` the
    centres), as :func:`warp_view` with ``−yaw`` does, without reflected borders.
    """
    h, w = image.shape[:2]
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    base_w, base_h = (w, h) if c >= s else (h, w)
    k = min(1.0, w / (c * base_w + s * base_h), h / (s * base_w + c * base_h))
    out_w, out_h = max(8, int(k * base_w) - 2), max(8, int(k * base_h) - 2)
    rotation = np.array([[math.cos(-yaw), -math.sin(-yaw)], [math.sin(-yaw), math.cos(-yaw)]])
    centre_in, centre_out = np.array([(w - 1) / 2.0, (h - 1) / 2.0]), np.array([(out_w - 1) / 2.0, (out_h - 1) / 2.0])
    m = np.hstack([rotation, (centre_in - rotation @ centre_out)[:, None]])
    return cv2.warpAffine(image, m, (out_w, out_h), flags=interpolation | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT_101)


def centre_weights(shape: tuple[int, int]) -> np.ndarray:
    """Separable Hann window: weight 1 at the centre falling to 0 at the border."""
    return np.outer(np.hanning(shape[0] + 2)[1:-1], np.hanning(shape[1] + 2)[1:-1])


def _parabola_vertex(values: Sequence[float], k: int) -> float:
    """Sub-step offset of the maximum at index ``k`` from its two neighbours (0 at the ends)."""
    if k == 0 or k == len(values) - 1:
        return 0.0
    lo, mid, hi = values[k - 1], values[k], values[k + 1]
    curvature = lo - 2.0 * mid + hi
    return float(np.clip(0.5 * (lo - hi) / curvature, -0.5, 0.5)) if curvature < 0 else 0.0


@dataclass(frozen=True)
class RotationSearch:
    """Best yaw and scale of a grid search.

    Attributes
    ----------
    yaw, scale : float
        Refined best yaw (radians) and scale.
    score : float
        Score at the best grid point.
    scores : ndarray, shape (len(angles), len(scales))
        Every evaluated score.
    """

    yaw: float
    scale: float
    score: float
    scores: np.ndarray


def rotation_search(score_fn: Callable[[float, float], float], angles: Sequence[float], *,
                    scales: Sequence[float] = (1.0,)) -> RotationSearch:
    """Evaluate a score over a grid of yaws (and scales) and refine the best by parabolas.

    Parameters
    ----------
    score_fn : callable ``(yaw, scale) -> float``
        Higher is better, e.g. the best Schwartz score of the query turned
        back by ``yaw`` and scaled by ``1 / scale`` near its coarse place.
    angles : sequence of float
        Evenly spaced yaws in radians, increasing (e.g. −3°…3° in 0.5°).
    scales : sequence of float, optional
        Evenly spaced scales, increasing (e.g. 0.97, 0.985, 1, 1.015, 1.03).

    Returns
    -------
    RotationSearch
        Refinement along each axis uses the best point's two neighbours,
        so the result is within half a step of the best grid point.
    """
    angles, scales = np.asarray(angles, float), np.asarray(scales, float)
    for name, grid in (("angles", angles), ("scales", scales)):
        if grid.ndim != 1 or len(grid) == 0 or (len(grid) > 1 and not (np.diff(grid) > 0).all()):
            raise UserError(f"rotation_search: {name} must be a non-empty increasing sequence")
    scores = np.array([[float(score_fn(float(a), float(s))) for s in scales] for a in angles])
    ia, js = np.unravel_index(int(np.argmax(scores)), scores.shape)
    yaw, scale = float(angles[ia]), float(scales[js])
    if len(angles) > 1:
        yaw += _parabola_vertex(scores[:, js], ia) * float(angles[1] - angles[0])
    if len(scales) > 1:
        scale += _parabola_vertex(scores[ia, :], js) * float(scales[1] - scales[0])
    return RotationSearch(yaw, scale, float(scores[ia, js]), scores)


def tensor_yaw(template: np.ndarray, map_features: np.ndarray, place: Peak, *, stride: int = 1) -> float:
    """Yaw of a query from its orientation-tensor features and the map's at its place: no search.

    For features whose phase is ``arg I20`` (such as I20/|I11|) the complex
    Schwartz score ignores a common phase, so the unturned search already
    finds a slightly turned query; the phase of the same scalar product,
    ``½·arg Σ map · conj(query)`` weighted towards the centre (pixels far
    from it are displaced by the turn), is then its yaw, for the price of
    one scalar product.

    Parameters
    ----------
    template : ndarray of complex, (h, w)
        The query's features.
    map_features : ndarray of complex
        The map's feature image.
    place : Peak
        The query's top-left placement in the map.
    stride : int
        Use every ``stride``-th pixel in both axes (smooth features give the
        same yaw from every third pixel: 0.10–0.18° median error on the
        default queries either way).

    Returns
    -------
    float
        Yaw in radians (0 when the window leaves the map).
    """
    h, w = template.shape
    window = map_features[place.iy:place.iy + h, place.ix:place.ix + w]
    if window.shape != template.shape:
        return 0.0
    # vecdot conjugates its first argument and sums each row: no copy of the (strided) map window
    sampled = template[::stride, ::stride] * _centre_weights32(h, w)[::stride, ::stride]
    return 0.5 * float(np.angle(np.vecdot(sampled, window[::stride, ::stride]).sum()))


def turn_features(features: np.ndarray, yaw: float, *, scale: float = 1.0, margin: int = 0, stride: int = 1,
                  phase: bool = False) -> np.ndarray:
    """Orientation features of the query turned back by ``yaw`` (and ``scale``), by moving their pixels.

    Turning a picture by θ also multiplies its I20 by a common phase
    ``e^{-2iθ}``, which the complex Schwartz score ignores; so moving the
    feature pixels (bilinear, real and imaginary parts as two channels) is
    all a score needs, at a fraction of warping the gray picture and
    computing its features again. The tensor's filters are isotropic and a
    few per cent of scale change their width by as little, so the moved
    features are those of the warped picture (Schwartz scores above 0.995
    between the two for turns of 2–3° and scales of ±2 %,
    ``tests/test_rotation.py``).

    Parameters
    ----------
    features : ndarray of complex, (h, w)
    yaw : float
        The query's yaw (radians); the result is its features turned back by it.
    scale : float
        The query's scale: the result samples the features ``1/scale`` apart,
        as :func:`warp_view` with ``1/scale`` does the picture.
    margin : int
        Border dropped on each side (where the turn would bring in pixels from outside).
    stride : int
        Keep every ``stride``-th pixel of what is left, in both axes.
    phase : bool
        Also give the features the phase a turned-back picture's features
        have (``e^{2i·yaw}``), so that :func:`tensor_yaw` reads the yaw left
        after the turn; scores do not need it.

    Returns
    -------
    ndarray of complex64
        Pixel (i, j) is the turned-back feature at (margin + stride·i, margin + stride·j).
    """
    h, w = features.shape
    c = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    cos, sin = np.cos(-yaw) / scale, np.sin(-yaw) / scale
    turn = np.array([[cos, -sin], [sin, cos]])
    # output pixel q samples the input at c + turn·(margin + stride·q − c) (warp_view's convention)
    m = np.hstack([turn * stride, (c + turn @ (np.array([margin, margin]) - c))[:, None]])
    size = ((w - 2 * margin - 1) // stride + 1, (h - 2 * margin - 1) // stride + 1)
    pairs = np.ascontiguousarray(features, np.complex64).view(np.float32).reshape(h, w, 2)
    turned = cv2.warpAffine(pairs, m, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_REFLECT_101)
    out = np.ascontiguousarray(turned).view(np.complex64)[..., 0]
    if phase:
        out *= np.complex64(np.exp(2j * yaw))
    return out


@functools.lru_cache(maxsize=16)
def _centre_weights32(h: int, w: int) -> np.ndarray:
    return centre_weights((h, w)).astype(np.float32)


#: The phase's yaw and the polish use every this many pixels of the features, for a ninth of the
#: cost: I20/|I11| is smoothed over σ = 2.5 px, so samples 3 px apart still resolve it.
SAMPLE_STRIDE = 3
