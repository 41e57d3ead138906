"""Terrazzo: crushed marble chips set in cement, ground flat and polished.

A floor family unlike wood: no planks, no grain direction, and texture at
every scale from sand (0.5 mm) to chips of 2–20 mm, so it is rich and
unique like parquet but isotropic. Made as the floor is made: chips of a few
stones (white, grey and black marble, red and yellow limestone) in their
graded sizes are scattered over the cement until they cover about half of
it; grinding cuts each chip into a flat, angular section. The cement holds
sand; each chip has its own tone and the fine crystal texture of its stone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ._noise import smooth_noise


@dataclass(frozen=True)
class TerrazzoStyle:
    """What a terrazzo mix looks like (colours sRGB BGR 0–255, sizes in mm).

    ``stones`` and ``shares`` give each stone's colour and share of the chips;
    chip sizes are log-normal (aggregate is graded by sieves: many small,
    few large) and clipped to ``chip_mm``.
    """

    cement_bgr: tuple[float, float, float] = (150.0, 160.0, 166.0)
    sand_contrast: float = 0.07
    stones: tuple[tuple[float, float, float], ...] = ((214.0, 220.0, 224.0), (118.0, 124.0, 128.0),
                                                      (48.0, 48.0, 52.0), (92.0, 104.0, 158.0),
                                                      (128.0, 172.0, 198.0))
    shares: tuple[float, ...] = (0.35, 0.25, 0.15, 0.15, 0.10)
    coverage: float = 0.55
    chip_median_mm: float = 4.0
    chip_log_sigma: float = 0.5
    chip_mm: tuple[float, float] = (1.5, 20.0)
    tone_sigma: float = 0.08
    crystal_contrast: float = 0.05


def _chips(width_mm: float, height_mm: float, style: TerrazzoStyle, rng: np.random.Generator):
    """Centres, vertices (mm) and stone of every chip, enough to cover ``coverage`` of the floor."""
    mean_area = math.pi * (style.chip_median_mm / 2) ** 2 * math.exp(2 * style.chip_log_sigma ** 2) * 0.75
    # Chips fall independently, so covered share = 1 − exp(−density · area).
    count = int(-math.log(1 - style.coverage) * width_mm * height_mm / mean_area)
    radius = np.clip(np.exp(np.log(style.chip_median_mm / 2) + style.chip_log_sigma * rng.standard_normal(count)),
                     style.chip_mm[0] / 2, style.chip_mm[1] / 2)
    centre = rng.uniform((0.0, 0.0), (width_mm, height_mm), (count, 2))
    angles = np.sort(rng.uniform(0.0, 2 * math.pi, (count, 7)), axis=1)   # a crushed, angular section
    reach = radius[:, None] * rng.uniform(0.55, 1.0, (count, 7))
    stretch = rng.uniform(1.0, 1.6, count)[:, None]                        # flaky chips are longer
    turn = rng.uniform(0.0, math.pi, count)[:, None]
    x, y = reach * np.cos(angles) * stretch, reach * np.sin(angles)
    vertices = np.stack([centre[:, None, 0] + x * np.cos(turn) - y * np.sin(turn),
                         centre[:, None, 1] + x * np.sin(turn) + y * np.cos(turn)], axis=-1)
    stone = rng.choice(len(style.stones), count, p=np.asarray(style.shares) / sum(style.shares))
    return vertices, stone


def render_terrazzo(shape: tuple[int, int], mm_per_px: float, rng: np.random.Generator,
                    style: TerrazzoStyle = TerrazzoStyle()) -> np.ndarray:
    """A terrazzo floor of ``shape`` pixels at ``mm_per_px`` (uint8 BGR).

    Parameters
    ----------
    shape : (int, int)
        ``(rows, columns)``.
    mm_per_px : float
    rng : numpy.random.Generator
        The floor is a function of its state.
    style : TerrazzoStyle

    Returns
    -------
    numpy.ndarray
    """
    rows, cols = shape
    vertices, stone = _chips(cols * mm_per_px, rows * mm_per_px, style, rng)
    labels = np.zeros(shape, np.int32)                       # 0: cement, k: chip k − 1
    polygons = np.round(vertices / mm_per_px * 16).astype(np.int32)      # 4 fractional bits
    for k, polygon in enumerate(polygons):
        cv2.fillConvexPoly(labels, polygon, k + 1, cv2.LINE_8, 4)
    colours = np.asarray(style.stones, np.float32)[stone]
    colours *= np.exp(style.tone_sigma * rng.standard_normal((len(stone), 1))).astype(np.float32)
    palette = np.vstack([np.asarray(style.cement_bgr, np.float32)[None], colours])
    image = palette[labels]
    del labels
    sand = smooth_noise(shape, 0.6 / mm_per_px, 0.6 / mm_per_px, rng)          # sand grains and crystals
    coarse = smooth_noise(shape, 2.0 / mm_per_px, 2.0 / mm_per_px, rng)
    grain = 1.0 + style.sand_contrast * sand + style.crystal_contrast * coarse
    image *= grain[..., None]
    return np.clip(image, 0, 255).astype(np.uint8)
