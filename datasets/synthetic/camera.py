"""The simulated downward camera: a 320×240 webcam 33 cm above the floor.

A view is made as a camera makes it. The floor picture (sRGB, rendered at
twice the camera's resolution) is turned into linear light, blurred by the
lens and the pixel aperture, sampled at the pose (DESIGN.md: the pose is
the floor position of the image centre; yaw 0 puts image u along floor +x
and v along floor +y), lit by the sitting's light (:mod:`.lighting`),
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

from ..session import Pose
from .floors import Floor
from .lighting import DayLight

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
    """

    height: int = 240
    width: int = 320
    mm_per_px: float = 1.25
    corner_illumination: float = 0.4
    blur_px: float = 0.5
    electrons_at_white: float = 2500.0
    read_noise_electrons: float = 8.0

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
    if light.room_gradient:
        s = camera.mm_per_px * scale / 1000.0
        c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
        x = pose.x_m + s * (c * u - sn * v) - light.room_centre_m[0]
        y = pose.y_m + s * (sn * u + c * v) - light.room_centre_m[1]
        along = math.cos(light.room_angle) * x + math.sin(light.room_angle) * y
        field = field * (1.0 + light.room_gradient * along / light.room_size_m)
    return (light.gain * field * vignetting(camera)).astype(np.float32)


def render_view(floor: Floor, pose: Pose, *, camera: Camera, lighting: DayLight, rng: np.random.Generator,
                scale: float = 1.0) -> np.ndarray:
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
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    cu, cv = (camera.width - 1) / 2, (camera.height - 1) / 2
    col0, row0 = (float(t) for t in floor.to_pixel(pose.x_m, pose.y_m))
    half = step * (abs(c) * cu + abs(s) * cv), step * (abs(s) * cu + abs(c) * cv)
    margin = int(math.ceil(4 * sigma)) + 2
    left, top = int(math.floor(col0 - half[0])) - margin, int(math.floor(row0 - half[1])) - margin
    right, bottom = int(math.ceil(col0 + half[0])) + margin + 1, int(math.ceil(row0 + half[1])) + margin + 1
    rows, cols = floor.image.shape[:2]
    if left < 0 or top < 0 or right > cols or bottom > rows:
        raise ValueError(f"view at ({pose.x_m:.3f}, {pose.y_m:.3f}) m reaches beyond the floor "
                         f"(extent {tuple(round(e, 3) for e in floor.extent_m())} m)")
    patch = _srgb_to_linear()[floor.image[top:bottom, left:right]]
    patch = cv2.GaussianBlur(patch, (0, 0), sigma)
    affine = np.array([[step * c, -step * s, col0 - left - step * (c * cu - s * cv)],
                       [step * s, step * c, row0 - top - step * (s * cu + c * cv)]], np.float64)
    radiance = cv2.warpAffine(patch, affine, (camera.width, camera.height),
                              flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)

    light = illumination(camera, lighting, pose, scale)
    flicker = math.exp(rng.normal(0.0, lighting.flicker)) if lighting.flicker else 1.0
    signal = radiance * (light * flicker)[..., None] * np.asarray(lighting.white_balance, np.float32)
    signal += lighting.flare
    electrons = np.clip(signal, 0.0, None) * camera.electrons_at_white
    noise = np.sqrt(electrons + camera.read_noise_electrons ** 2)
    electrons += noise * rng.standard_normal(electrons.shape, dtype=np.float32)
    linear = np.clip(electrons / camera.electrons_at_white, 0.0, 1.0)
    return np.round(255.0 * linear ** (1.0 / _GAMMA)).astype(np.uint8)
