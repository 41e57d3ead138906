"""What every mosaicing strategy shares: the result type and composing frames onto a canvas.

Strategies (sequential as in the thesis, global over the pair graph) only
decide *where* each frame goes; :func:`compose` paints the frames there,
either juxtaposed (each map pixel from one frame, as the thesis did) or
feathered (overlaps blended with weights falling off towards frame borders).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np


@dataclass
class MosaicResult:
    """Placements of every frame and the composed mosaics.

    Attributes
    ----------
    placements : ndarray, shape (N, 3)
        Map-pixel position of each frame centre and its yaw (radians); NaN
        rows for frames the strategy left out (e.g. every other stop).
    features : ndarray
        The feature mosaic (float32 or complex64).
    gray : ndarray
        uint8 gray mosaic for people.
    report : dict
        JSON-serialisable diagnostics (pair scores, residuals, ...).
    """

    placements: np.ndarray
    features: np.ndarray
    gray: np.ndarray
    report: dict = field(default_factory=dict)


def frame_transform(placement: np.ndarray, frame_size: tuple[int, int]) -> np.ndarray:
    """2×3 affine taking frame pixel (u, v) to map pixel for a placement ``(x, y, yaw)``."""
    h, w = frame_size
    x, y, yaw = placement
    c, s = np.cos(yaw), np.sin(yaw)
    cu, cv_ = (w - 1) / 2.0, (h - 1) / 2.0
    return np.array([[c, -s, x - (c * cu - s * cv_)],
                     [s, c, y - (s * cu + c * cv_)]])


def shift_to_canvas(placements: np.ndarray, frame_size: tuple[int, int], margin: int = 0) -> tuple[np.ndarray, tuple[int, int]]:
    """Translate placements so every frame lies inside a canvas starting at (0, 0).

    Returns
    -------
    placements : ndarray
        Shifted copy.
    shape : (int, int)
        ``(height, width)`` of the canvas that holds all frames plus ``margin``.
    """
    h, w = frame_size
    ok = ~np.isnan(placements[:, 0])
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], float)
    pts = np.vstack([corners @ frame_transform(p, frame_size)[:, :2].T + frame_transform(p, frame_size)[:, 2]
                     for p in placements[ok]])
    lo = np.floor(pts.min(axis=0)) - margin
    hi = np.ceil(pts.max(axis=0)) + margin
    out = placements.copy()
    out[ok, 0] -= lo[0]
    out[ok, 1] -= lo[1]
    return out, (int(hi[1] - lo[1]) + 1, int(hi[0] - lo[0]) + 1)


def _feather_weight(frame_size: tuple[int, int]) -> np.ndarray:
    """Weight rising linearly from the frame border to its middle (distance to the nearest edge)."""
    h, w = frame_size
    ys = np.minimum(np.arange(h), np.arange(h)[::-1]) + 1.0
    xs = np.minimum(np.arange(w), np.arange(w)[::-1]) + 1.0
    return np.minimum.outer(ys, xs).astype(np.float32)


def feather_weights(inside: np.ndarray) -> np.ndarray:
    """Feather weights of a frame that covers only ``inside`` of its array (a turned frame's canvas):
    the distance (px) to the nearest pixel outside, as :func:`_feather_weight` is for a whole rectangle."""
    padded = np.pad(inside.astype(np.uint8), 1)
    return cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1].astype(np.float32)


def _warp(image: np.ndarray, m: np.ndarray, shape: tuple[int, int], interpolation: int) -> np.ndarray:
    if np.iscomplexobj(image):
        re = cv2.warpAffine(np.ascontiguousarray(image.real), m, shape[::-1], flags=interpolation)
        im = cv2.warpAffine(np.ascontiguousarray(image.imag), m, shape[::-1], flags=interpolation)
        return (re + 1j * im).astype(np.complex64)
    return cv2.warpAffine(image, m, shape[::-1], flags=interpolation)


def frame_roi(m: np.ndarray, frame_size: tuple[int, int], shape: tuple[int, int]):
    """Canvas slices covering a warped frame (one pixel of margin) and the warp relative to them."""
    h, w = frame_size
    corners = np.array([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], float) @ m[:, :2].T + m[:, 2]
    x0, y0 = np.maximum(np.floor(corners.min(axis=0)).astype(int) - 1, 0)
    x1 = min(int(np.ceil(corners[:, 0].max())) + 2, shape[1])
    y1 = min(int(np.ceil(corners[:, 1].max())) + 2, shape[0])
    if x1 <= x0 or y1 <= y0:
        return None, None
    m_roi = m.copy()
    m_roi[:, 2] -= (x0, y0)
    return (slice(y0, y1), slice(x0, x1)), m_roi


@dataclass
class WarpedFrame:
    """One frame's layers warped onto its box of the canvas, ready to be added.

    Attributes
    ----------
    roi : (slice, slice)
        The canvas rows and columns the frame covers (one pixel of margin).
    layers : list of ndarray
        Each layer warped into ``roi``: times ``weight`` (feather), or as is
        (juxtapose).
    weight : ndarray
        float32 weight of each pixel of ``roi`` (juxtapose: 0 or 1).
    """

    roi: tuple[slice, slice]
    layers: list
    weight: np.ndarray


def warp_frame(layers: list[np.ndarray], placement: np.ndarray, shape: tuple[int, int], *, mode: str,
               weight: np.ndarray | None = None, dtypes: list | None = None) -> WarpedFrame | None:
    """A frame's layers (same size) warped to its placement on a canvas of ``shape``; None when off it.

    ``weight`` is the frame's own weight (default: :func:`_feather_weight` for
    ``feather``, ones for ``juxtapose``); ``dtypes`` the canvas's dtype of each
    layer (default: its own).
    """
    frame_size = layers[0].shape[:2]
    if weight is None:
        weight = _feather_weight(frame_size) if mode == "feather" else np.ones(frame_size, np.float32)
    m = frame_transform(placement, frame_size)
    exact = abs(placement[2]) < 1e-9 and np.allclose(m[:, 2], np.round(m[:, 2]))
    interp = cv2.INTER_NEAREST if exact else cv2.INTER_LINEAR
    # Warp into the frame's bounding box only: the cost stays per frame, not per canvas.
    roi, m_roi = frame_roi(m, frame_size, shape)
    if roi is None:
        return None
    roi_shape = (roi[0].stop - roi[0].start, roi[1].stop - roi[1].start)
    warped_weight = cv2.warpAffine(weight, m_roi, roi_shape[::-1], flags=interp)
    out = []
    for layer, dtype in zip(layers, dtypes or [layer.dtype for layer in layers]):
        warped = _warp(layer.astype(dtype, copy=False), m_roi, roi_shape, interp)
        out.append(warped * warped_weight if mode == "feather" else warped)
    if mode == "juxtapose":
        warped_weight = (warped_weight > 0.5).astype(np.float32)
    return WarpedFrame(roi, out, warped_weight)


def add_frame(canvases: list[np.ndarray], weight_sum: np.ndarray, frame: WarpedFrame, *, mode: str,
              origin: tuple[int, int] = (0, 0)) -> None:
    """Add a warped frame to canvases whose pixel (0, 0) is canvas pixel ``origin`` (y, x): the part
    of the frame's box that lies on them (feather: summed; juxtapose: the frame replaces what was there)."""
    (ys, xs), (oy, ox) = frame.roi, origin
    h, w = weight_sum.shape
    y0, y1 = max(ys.start - oy, 0), min(ys.stop - oy, h)
    x0, x1 = max(xs.start - ox, 0), min(xs.stop - ox, w)
    if y1 <= y0 or x1 <= x0:
        return
    cut = (slice(y0 + oy - ys.start, y1 + oy - ys.start), slice(x0 + ox - xs.start, x1 + ox - xs.start))
    here = (slice(y0, y1), slice(x0, x1))
    if mode == "juxtapose":
        inside = frame.weight[cut] > 0
        for canvas, layer in zip(canvases, frame.layers):
            canvas[here][inside] = layer[cut][inside]
        weight_sum[here][inside] = 1.0
    else:
        for canvas, layer in zip(canvases, frame.layers):
            canvas[here] += layer[cut]
        weight_sum[here] += frame.weight[cut]


def finish_feather(canvases: list[np.ndarray], weight_sum: np.ndarray) -> None:
    """Divide feathered sums by their summed weights, where any frame covers the canvas."""
    covered = weight_sum > 0
    for canvas in canvases:
        canvas[covered] /= weight_sum[covered]


def check_mode(mode: str) -> None:
    """A ValueError unless ``mode`` is a compose mode."""
    if mode not in ("juxtapose", "feather"):
        raise ValueError(f"compose mode must be 'juxtapose' or 'feather', not {mode!r}")


def compose(images: list[np.ndarray], placements: np.ndarray, shape: tuple[int, int], *,
            mode: str = "juxtapose", weights: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Paint frames onto a canvas at their placements.

    Parameters
    ----------
    images : list of ndarray
        One H×W array per frame (float32 or complex64), all the same size.
    placements : ndarray, shape (N, 3)
        Where each frame centre goes (NaN rows are skipped).
    shape : (int, int)
        Canvas ``(height, width)``.
    mode : {"juxtapose", "feather"}
        ``juxtapose``: each canvas pixel comes from the last frame covering it
        (the thesis's mosaics). ``feather``: overlaps are averaged with
        weights that fall to zero at frame borders, so seams carry no false
        texture.
    weights : list of ndarray, optional
        Per-frame weights replacing the rectangle's (:func:`feather_weights` of
        the pixels a turned frame's canvas really shows; 0 elsewhere).

    Returns
    -------
    mosaic : ndarray
        The canvas, dtype of the images; 0 where no frame covers it.
    coverage : ndarray
        float32 canvas of summed weights (juxtapose: 1 where covered).

    See Also
    --------
    methods.mosaic.compose_tiles.compose_tiles : the same canvas, tile by tile.
    """
    check_mode(mode)
    dtype = np.complex64 if any(np.iscomplexobj(im) for im in images) else np.float32
    acc = np.zeros(shape, dtype)
    weight_sum = np.zeros(shape, np.float32)
    for k, (image, placement) in enumerate(zip(images, placements)):
        if np.isnan(placement[0]):
            continue
        frame = warp_frame([image], placement, shape, mode=mode, weight=None if weights is None else weights[k],
                           dtypes=[dtype])
        if frame is not None:
            add_frame([acc], weight_sum, frame, mode=mode)
    if mode == "feather":
        finish_feather([acc], weight_sum)
    return acc, weight_sum


def to_uint8(image: np.ndarray, coverage: np.ndarray | None = None) -> np.ndarray:
    """Stretch a real image to uint8 for people (1st–99th percentile of covered pixels)."""
    values = np.abs(image) if np.iscomplexobj(image) else image
    mask = coverage > 0 if coverage is not None else np.ones(values.shape, bool)
    if not mask.any():
        return np.zeros(values.shape, np.uint8)
    lo, hi = np.percentile(values[mask], [1, 99])
    scaled = (values - lo) / (hi - lo) * 255.0 if hi > lo else np.zeros_like(values)
    out = np.clip(scaled, 0, 255).astype(np.uint8)
    out[~mask] = 0
    return out
