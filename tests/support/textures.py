"""Smooth random textures with a known seed, and the camera's stretch to 0-255."""

from __future__ import annotations

import cv2
import numpy as np


def smooth_noise(shape, seed: int, *, sigma: float = 2.0, complex_: bool = False) -> np.ndarray:
    """Gaussian noise blurred over ``sigma`` px: float32, or complex64 with independent real and
    imaginary parts (a stand-in for complex features such as I20/|I11|)."""
    rng = np.random.default_rng(seed)

    def smooth():
        return cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma)

    return (smooth() + 1j * smooth()).astype(np.complex64) if complex_ else smooth()


def to_uint8(image: np.ndarray) -> np.ndarray:
    """``image`` stretched to the full 0–255 range, as a camera's auto-exposure would."""
    low, high = float(image.min()), float(image.max())
    return ((image - low) / (high - low) * 255).astype(np.uint8)
