"""Where one picture's content lies in another, to sub-pixel precision."""


import cv2
import numpy as np


def gray(image: np.ndarray, blur: float = 0.0) -> np.ndarray:
    g = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
    return cv2.GaussianBlur(g, (0, 0), blur) if blur else g


def content_shift(a: np.ndarray, b: np.ndarray, margin: int = 20) -> np.ndarray:
    """Where b's content lies in a (px, sub-pixel): correlation peak with a 2-D quadratic fit.

    Both images are blurred first: a smooth peak makes the quadratic fit unbiased.
    """
    a, b = gray(a, 2.0), gray(b, 2.0)
    score = cv2.matchTemplate(a, b[margin:-margin, margin:-margin], cv2.TM_CCOEFF_NORMED)
    _, _, _, (x, y) = cv2.minMaxLoc(score)
    dy, dx = (g.ravel() for g in np.mgrid[-1:2, -1:2])
    design = np.stack([np.ones(9), dx, dy, dx * dx, dx * dy, dy * dy], axis=1)
    c = np.linalg.lstsq(design, score[y - 1:y + 2, x - 1:x + 2].ravel(), rcond=None)[0]
    offset = np.linalg.solve([[2 * c[3], c[4]], [c[4], 2 * c[5]]], -c[1:3])
    return np.array([x + offset[0] - margin, y + offset[1] - margin])
