"""What a cheap webcam on a moving robot adds to a frame: defocus, motion blur, lens distortion, exposure steps.

The survey and the ``normal`` queries are taken at rest with a sharp,
distortion-free camera (the thesis's conditions). The ``hard`` query set
adds, per frame, what a real webcam on a moving robot does; each magnitude
and its reason is in docs/synthetic-data.md ("The hard query set"):

- defocus: a fixed-focus lens focused farther than 33 cm blurs every point
  into a disc (:attr:`Optics.defocus_radius_px`);
- motion blur: the robot moves during the exposure, smearing the image
  along the direction of travel (:attr:`Optics.motion_blur_px`);
- radial distortion: a wide, cheap lens bends straight lines, uncorrected
  (:attr:`Optics.k1`);
- auto exposure: the frame's exposure differs from its neighbours' by the
  camera's discrete steps (:attr:`Optics.exposure`).

All act where they act physically: blur on the light reaching the sensor
(linear light, before noise and gamma), distortion on where each pixel looks.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Optics:
    """The optical and exposure state of one frame (defaults: none of it).

    Attributes
    ----------
    defocus_radius_px : float
        Radius of the blur disc, in camera pixels.
    motion_blur_px : float
        Length of the smear, in camera pixels.
    travel_angle : float
        Direction of travel in floor axes (radians from +x towards +y); the
        survey's columns run along +y.
    k1 : float
        Radial distortion: a point at normalised radius r (``tan`` of its
        field angle) is imaged at ``r · (1 + k1 · r²)``; negative is barrel.
    exposure : float
        Exposure of this frame relative to the session's (auto exposure).
    """

    defocus_radius_px: float = 0.0
    motion_blur_px: float = 0.0
    travel_angle: float = math.pi / 2
    k1: float = 0.0
    exposure: float = 1.0

    @property
    def blurs(self) -> bool:
        return self.defocus_radius_px > 0 or self.motion_blur_px > 0

    def reach(self, half_diagonal: float) -> float:
        """Factor by which distortion widens the floor seen, at normalised half-diagonal ``half_diagonal``."""
        return 1.0 / (1.0 + self.k1 * half_diagonal ** 2) if self.k1 < 0 else 1.0

    def to_dict(self) -> dict:
        return asdict(self)


def blur_kernel(optics: Optics, step: float) -> np.ndarray | None:
    """The defocus disc convolved with the motion smear, in floor pixels (``step`` per camera pixel).

    Both are drawn by supersampling (8 × 8 per pixel for the disc, four
    points per pixel of length for the smear). Returns None when the optics
    blur nothing; the kernel sums to 1.
    """
    if not optics.blurs:
        return None
    radius = optics.defocus_radius_px * step
    length = optics.motion_blur_px * step
    half = int(math.ceil(radius + length / 2)) + 1
    size = 2 * half + 1
    sub = (np.arange(8) + 0.5) / 8 - 0.5
    offsets = np.arange(size) - half
    fine = (offsets[:, None] + sub[None, :]).ravel()                   # subsample positions along an axis
    inside = (fine[:, None] ** 2 + fine[None, :] ** 2) <= max(radius, 1e-3) ** 2
    disc = inside.reshape(size, 8, size, 8).mean(axis=(1, 3)).astype(np.float32)
    if disc.sum() == 0:
        disc[half, half] = 1.0
    if length <= 0:
        return disc / disc.sum()
    smear = np.zeros((size, size), np.float32)
    t = np.linspace(-0.5, 0.5, max(2, int(math.ceil(4 * length)) + 1))
    x = half + t * length * math.cos(optics.travel_angle)
    y = half + t * length * math.sin(optics.travel_angle)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        np.add.at(smear, (y0 + dy, x0 + dx), w)                        # bilinear splats along the path
    kernel = cv2.filter2D(disc, -1, smear / smear.sum(), borderType=cv2.BORDER_CONSTANT)
    return kernel / kernel.sum()


def undistorted_pixels(width: int, height: int, focal_px: float, k1: float) -> tuple[np.ndarray, np.ndarray]:
    """For every pixel of the distorted image, the pixel an ideal camera would have seen there.

    Inverts ``r_d = r_u (1 + k1 r_u²)`` by fixed-point iteration (converges
    in a few steps for |k1| r² ≪ 1). Returns float32 ``(u, v)`` images.
    """
    cu, cv = (width - 1) / 2, (height - 1) / 2
    x_d = ((np.arange(width, dtype=np.float64) - cu) / focal_px)[None, :].repeat(height, 0)
    y_d = ((np.arange(height, dtype=np.float64) - cv) / focal_px)[:, None].repeat(width, 1)
    x_u, y_u = x_d.copy(), y_d.copy()
    for _ in range(8):
        factor = 1.0 + k1 * (x_u * x_u + y_u * y_u)
        x_u, y_u = x_d / factor, y_d / factor
    return (cu + focal_px * x_u).astype(np.float32), (cv + focal_px * y_u).astype(np.float32)
