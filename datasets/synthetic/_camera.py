"""The simulated downward camera: a 320×240 webcam 33 cm above the floor.

A view is made as a camera makes it. The floor picture (sRGB, rendered at
twice the camera's resolution) is turned into linear light, blurred by the
lens and the pixel aperture, sampled at the pose (docs/sessions.md: the pose is
the floor position of the image centre; yaw 0 puts image u along floor +x
and v along floor +y), lit by the sitting's light (:mod:`._lighting`),
darkened towards the corners by the lens (vignetting), read out with shot
and read noise, and encoded with the sRGB-like gamma of a webcam into 8 bits.
JPEG compression happens when a session is written
(``datasets.write_session``), as it does in a real recorder.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

import cv2
import numpy as np

from .._session import Pose
from ._floors import Floor
from ._lighting import DayLight, sunlit
from ._optics import Optics, blur_kernel, undistorted_pixels

_GAMMA = 2.2


@dataclass(frozen=True)
class Camera:
    """A webcam looking straight down.

    Attributes
    ----------
    height, width : int
        Image size (the thesis: 240 × 320).
    mm_per_px : float
        Floor distance per pixel at the nominal height (1.25 mm at 33 cm).
    corner_illumination : float
        Relative illumination in the image corners (1 = no vignetting);
        falls off as ``(1 + k r²)⁻²``, the cos⁴ law of a simple lens.
    blur_px : float
        Standard deviation (output pixels) of the lens and demosaicing blur.
    electrons_at_white : float
        Photo-electrons for a full-scale pixel: few, since a small webcam
        pixel at indoor light runs at high gain. Sets the shot noise.
    read_noise_electrons : float
        Read-out noise in electrons.
    distance_mm : float
        Lens above the floor; with ``mm_per_px`` it sets the focal length in
        pixels (:attr:`focal_px`), which lens distortion needs.
    """

    height: int = 240
    width: int = 320
    mm_per_px: float = 1.25
    corner_illumination: float = 0.4
    blur_px: float = 0.5
    electrons_at_white: float = 2500.0
    read_noise_electrons: float = 8.0
    distance_mm: float = 330.0

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: a pixel spans ``mm_per_px`` of floor at ``distance_mm``."""
        return self.distance_mm / self.mm_per_px

    @property
    def footprint_mm(self) -> tuple[float, float]:
        """``(width, height)`` of floor seen at the nominal height, in mm."""
        return self.width * self.mm_per_px, self.height * self.mm_per_px

    def to_dict(self) -> dict:
        return asdict(self)


@lru_cache(maxsize=8)
def vignetting(camera: Camera) -> np.ndarray:
    """Relative illumination over the image (float32 H×W, 1 at the centre).

    ``(1 + k r²)⁻²`` is cos⁴ of the field angle for a lens of focal length
    ``1/√k`` (r in half-diagonals); k is chosen so that the corners receive
    ``camera.corner_illumination``.
    """
    k = camera.corner_illumination ** -0.5 - 1.0
    u = (np.arange(camera.width, dtype=np.float32) - (camera.width - 1) / 2)[None, :]
    v = (np.arange(camera.height, dtype=np.float32) - (camera.height - 1) / 2)[:, None]
    r2 = (u * u + v * v) / (((camera.width - 1) / 2) ** 2 + ((camera.height - 1) / 2) ** 2)
    out = (1.0 + k * r2) ** -2
    out.setflags(write=False)
    return out


@lru_cache(maxsize=4)
def _undistorted(width: int, height: int, focal_px: float, k1: float) -> tuple[np.ndarray, np.ndarray]:
    return undistorted_pixels(width, height, focal_px, k1)


@lru_cache(maxsize=1)
def _srgb_to_linear() -> np.ndarray:
    return ((np.arange(256, dtype=np.float32) / 255.0) ** _GAMMA).astype(np.float32)


def illumination(camera: Camera, light: DayLight, pose: Pose, scale: float = 1.0) -> np.ndarray:
    """Linear light reaching each pixel, relative to the reference day (float32 H×W).

    The product of the sitting's gain, the footprint gradient (fixed to the
    camera), the room's fall-off (fixed to the floor) and the vignetting.
    """
    u = (np.arange(camera.width, dtype=np.float32) - (camera.width - 1) / 2)[None, :]
    v = (np.arange(camera.height, dtype=np.float32) - (camera.height - 1) / 2)[:, None]
    ca, sa = math.cos(light.gradient_angle), math.sin(light.gradient_angle)
    extent = abs(ca) * camera.width + abs(sa) * camera.height      # image size along the gradient
    field = 1.0 + light.gradient * (ca * u + sa * v) / extent
    if light.room_gradient or light.sun:
        s = camera.mm_per_px * scale / 1000.0
        c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
        x = pose.x_m + s * (c * u - sn * v)
        y = pose.y_m + s * (sn * u + c * v)
        if light.room_gradient:
            along = (math.cos(light.room_angle) * (x - light.room_centre_m[0])
                     + math.sin(light.room_angle) * (y - light.room_centre_m[1]))
            field = field * (1.0 + light.room_gradient * along / light.room_size_m)
        if light.sun:
            field = field * sunlit(light, x, y)
    return (light.gain * field * vignetting(camera)).astype(np.float32)


def render_view(floor: Floor, pose: Pose, *, camera: Camera, lighting: DayLight, rng: np.random.Generator,
                scale: float = 1.0, optics: Optics = Optics()) -> np.ndarray:
    """The picture the camera takes at ``pose``.

    Parameters
    ----------
    floor : Floor
        Must be at least twice as fine as ``camera.mm_per_px``.
    pose : Pose
        True floor position of the image centre and yaw of the image axes.
    camera : Camera
    lighting : DayLight
        The sitting's light.
    rng : numpy.random.Generator
        Draws the flicker and the sensor noise of this frame.
    scale : float
        Floor distance per pixel relative to ``camera.mm_per_px``: above 1
        when the camera is higher or tilted (sees more floor).
    optics : Optics
        Defocus, motion blur, lens distortion and exposure of this frame
        (default: a sharp, distortion-free frame at the session's exposure).

    Returns
    -------
    numpy.ndarray
        uint8 BGR image of ``camera.height`` × ``camera.width``.

    Raises
    ------
    ValueError
        When the view reaches beyond the floor.
    """
    step = camera.mm_per_px * scale / floor.mm_per_px        # floor pixels per camera pixel
    # Pixel aperture (a box of one pixel ≈ Gaussian σ 0.29) and lens blur, in floor pixels.
    sigma = step * math.hypot(0.29, camera.blur_px)
    kernel = blur_kernel(optics, step)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    cu, cv = (camera.width - 1) / 2, (camera.height - 1) / 2
    col0, row0 = (float(t) for t in floor.to_pixel(pose.x_m, pose.y_m))
    reach = step * optics.reach(math.hypot(cu, cv) / camera.focal_px)
    half = reach * (abs(c) * cu + abs(s) * cv), reach * (abs(s) * cu + abs(c) * cv)
    margin = int(math.ceil(4 * sigma)) + 2 + (0 if kernel is None else kernel.shape[0] // 2)
    left, top = int(math.floor(col0 - half[0])) - margin, int(math.floor(row0 - half[1])) - margin
    right, bottom = int(math.ceil(col0 + half[0])) + margin + 1, int(math.ceil(row0 + half[1])) + margin + 1
    rows, cols = floor.image.shape[:2]
    if left < 0 or top < 0 or right > cols or bottom > rows:
        raise ValueError(f"view at ({pose.x_m:.3f}, {pose.y_m:.3f}) m reaches beyond the floor "
                         f"(extent {tuple(round(e, 3) for e in floor.extent_m())} m)")
    patch = _srgb_to_linear()[floor.image[top:bottom, left:right]]
    patch = cv2.GaussianBlur(patch, (0, 0), sigma)
    if kernel is not None:
        patch = cv2.filter2D(patch, -1, kernel, borderType=cv2.BORDER_REFLECT)
    affine = np.array([[step * c, -step * s, col0 - left - step * (c * cu - s * cv)],
                       [step * s, step * c, row0 - top - step * (s * cu + c * cv)]], np.float64)
    if optics.k1:
        u, v = _undistorted(camera.width, camera.height, camera.focal_px, optics.k1)
        radiance = cv2.remap(patch, (affine[0, 0] * u + affine[0, 1] * v + affine[0, 2]).astype(np.float32),
                             (affine[1, 0] * u + affine[1, 1] * v + affine[1, 2]).astype(np.float32),
                             cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    else:
        radiance = cv2.warpAffine(patch, affine, (camera.width, camera.height),
                                  flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)

    light = illumination(camera, lighting, pose, scale) * np.float32(optics.exposure)
    flicker = math.exp(rng.normal(0.0, lighting.flicker)) if lighting.flicker else 1.0
    signal = radiance * (light * flicker)[..., None] * np.asarray(lighting.white_balance, np.float32)
    signal += lighting.flare
    electrons = np.clip(signal, 0.0, None) * camera.electrons_at_white
    noise = np.sqrt(electrons + camera.read_noise_electrons ** 2)
    electrons += noise * rng.standard_normal(electrons.shape, dtype=np.float32)
    linear = np.clip(electrons / camera.electrons_at_white, 0.0, 1.0)
    return np.round(255.0 * linear ** (1.0 / _GAMMA)).astype(np.uint8)
