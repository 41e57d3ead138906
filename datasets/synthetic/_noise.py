"""Smooth random fields: the raw material of wood grain, dirt and ring wobble.

A field that is smooth over σ pixels carries no detail finer than σ, so it is
drawn on a grid decimated by about σ/2, blurred there and enlarged with linear
interpolation. That keeps a 5000×5000 field at a fraction of a second, where
drawing and blurring it at full size would take seconds.
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def smooth_noise(shape: tuple[int, int], sigma_x: float, sigma_y: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Gaussian-correlated noise of zero mean and about unit standard deviation.

    Parameters
    ----------
    shape : (int, int)
        Output ``(rows, columns)``.
    sigma_x, sigma_y : float
        Correlation length in pixels along the columns (x) and rows (y);
        different values give anisotropic noise such as wood fibres.
    rng : numpy.random.Generator
        Source of the random numbers (the field is a function of its state).

    Returns
    -------
    numpy.ndarray
        float32 array of ``shape`` (enlarging smooths it a little, so the
        standard deviation is slightly below one where the grid was decimated).
    """
    rows, cols = shape
    fx = max(1, int(sigma_x / 2.0))
    fy = max(1, int(sigma_y / 2.0))
    low_rows, low_cols = math.ceil(rows / fy), math.ceil(cols / fx)
    low = rng.random((low_rows, low_cols), dtype=np.float32)
    low = cv2.GaussianBlur(low, (0, 0), sigmaX=max(sigma_x / fx, 0.3), sigmaY=max(sigma_y / fy, 0.3),
                           borderType=cv2.BORDER_REFLECT)
    low -= low.mean()
    low /= max(float(low.std()), 1e-12)
    if (low_rows, low_cols) == (rows, cols):
        return low
    return cv2.resize(low, (cols, rows), interpolation=cv2.INTER_LINEAR)
