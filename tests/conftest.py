"""What many test modules share: smooth random textures with a known seed, and children Ctrl-C can stop.

Import the helpers (``from conftest import smooth_noise``); pytest loads this
module first, so every test module gets the same one.
"""

from __future__ import annotations

import signal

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


def interruptible() -> None:
    """``preexec_fn`` of a child process a test stops with Ctrl-C (SIGINT): a test run started in the
    background inherits SIGINT ignored, and a Python started with it ignored never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
