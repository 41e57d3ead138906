"""Coarse stone: a granite-like rock of crystals of a few minerals, with partial (clone-stamped) repeats.

A floor family where texture repeats in part. Coarse-grained rock (granite,
gneiss, coarse sandstone slabs) is a mosaic of crystals of a few minerals,
each grain one tone with fine internal texture; grains are 2–15 mm, so a
camera frame holds hundreds of them. Photographs of such rock that are sold
as floor textures are made seamless and free of blemishes by retouching with
a soft clone brush: discs of the rock are painted over other places at part
opacity, so a patch of the floor shows, faintly or strongly, the texture of
another. That is made here the same way (:func:`clone_stamp`): every stamp
copies a disc from a source at least :attr:`StoneStyle.min_shift_mm` away,
with a soft edge and an opacity below one, so no place is an exact copy of
another, but some explain a view of another place in part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from ._noise import smooth_noise


@dataclass(frozen=True)
class StoneStyle:
    """What the rock looks like (colours sRGB BGR 0–255, sizes in mm) and how it was retouched."""

    minerals: tuple[tuple[float, float, float], ...] = ((188.0, 196.0, 206.0), (150.0, 150.0, 152.0),
                                                        (70.0, 72.0, 78.0), (146.0, 160.0, 196.0))
    shares: tuple[float, ...] = (0.40, 0.30, 0.15, 0.15)
    grain_median_mm: float = 8.0
    tone_sigma: float = 0.08          # grain-to-grain lightness within a mineral
    speckle_contrast: float = 0.06    # texture inside a grain
    mottle_contrast: float = 0.06     # slow colour variation of the slab
    stamps_per_m2: float = 14.0       # clone-brush strokes
    stamp_radius_mm: tuple[float, float] = (40.0, 110.0)
    stamp_opacity: tuple[float, float] = (0.45, 0.85)
    min_shift_mm: float = 250.0


class Stamp(NamedTuple):
    """One clone-brush stroke: a disc of ``radius_px`` copied from ``source`` onto ``target``
    (image ``(row, column)`` of the disc's bounding square's top-left corner) at ``opacity``."""

    target: tuple[int, int]
    source: tuple[int, int]
    radius_px: float
    opacity: float


def render_stone(shape: tuple[int, int], mm_per_px: float, rng: np.random.Generator,
                 style: StoneStyle = StoneStyle()) -> tuple[np.ndarray, list[Stamp]]:
    """uint8 BGR coarse stone of ``shape`` pixels at ``mm_per_px``, clone-stamped, and its stamps."""
    rows, cols = shape
    grain_px = style.grain_median_mm / mm_per_px
    seeds = max(16, int(rows * cols / (grain_px * grain_px)))
    marks = np.ones(shape, np.uint8)
    ys, xs = rng.integers(0, rows, seeds), rng.integers(0, cols, seeds)
    marks[ys, xs] = 0
    _, labels = cv2.distanceTransformWithLabels(marks, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    count = int(labels.max()) + 1
    mineral = rng.choice(len(style.minerals), size=count, p=np.asarray(style.shares) / sum(style.shares))
    tone = np.exp(rng.normal(0.0, style.tone_sigma, count))
    colours = np.asarray(style.minerals, np.float32)[mineral] * tone[:, None].astype(np.float32)
    image = colours[labels]
    speckle = smooth_noise(shape, 0.6 / mm_per_px, 0.6 / mm_per_px, rng)
    mottle = smooth_noise(shape, 60.0 / mm_per_px, 60.0 / mm_per_px, rng)
    image *= np.exp(style.speckle_contrast * speckle + style.mottle_contrast * mottle)[..., None]
    image = cv2.GaussianBlur(image, (0, 0), 0.35 / mm_per_px)   # crystal edges are not razor-sharp
    stamps = clone_stamp(image, mm_per_px, rng, style)
    return np.clip(image, 0, 255).astype(np.uint8), stamps


def clone_stamp(image: np.ndarray, mm_per_px: float, rng: np.random.Generator, style: StoneStyle) -> list[Stamp]:
    """Paint soft discs of ``image`` over other places of it, in place, at part opacity (a clone brush);
    returns the strokes."""
    rows, cols = image.shape[:2]
    area_m2 = rows * cols * (mm_per_px / 1000.0) ** 2
    shift_px = style.min_shift_mm / mm_per_px
    source = image.copy()   # the brush samples the unretouched photograph
    stamps = []
    for _ in range(rng.poisson(style.stamps_per_m2 * area_m2)):
        r = rng.uniform(*style.stamp_radius_mm) / mm_per_px
        side = int(math.ceil(2 * r)) + 1
        if side >= min(rows, cols) // 2:
            continue
        ty, tx = int(rng.integers(0, rows - side)), int(rng.integers(0, cols - side))
        for _try in range(16):
            sy, sx = int(rng.integers(0, rows - side)), int(rng.integers(0, cols - side))
            if math.hypot(sy - ty, sx - tx) >= shift_px:
                break
        else:
            continue
        yy, xx = np.mgrid[0:side, 0:side] - (side - 1) / 2.0
        edge = np.clip((r - np.hypot(yy, xx)) / (0.35 * r), 0.0, 1.0)   # soft brush: feathered third
        opacity = float(rng.uniform(*style.stamp_opacity))
        alpha = (opacity * edge * edge * (3 - 2 * edge)).astype(np.float32)[..., None]
        target = image[ty:ty + side, tx:tx + side]
        target[...] = (1 - alpha) * target + alpha * source[sy:sy + side, sx:sx + side]
        stamps.append(Stamp((ty, tx), (sy, sx), float(r), opacity))
    return stamps
