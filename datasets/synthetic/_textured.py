"""Floors from photographed textures (``datasets/textures/``), laid at a fixed scale.

The photographs were taken of real floors (asphalt, wooden planks, glazed
tiles, concrete) by others and for other purposes, so no method here was
developed on them. Their real size is not published; every texture pixel is
laid on :data:`TEXTURE_MM_PER_PX` of floor, chosen so that no camera frame
samples the floor finer than the texture holds detail: the thesis camera
takes 1.25 mm per pixel, and the ``hard`` query set sees down to 6 % less
(scale 1 − 3σ of 2 %), 1.175 mm. The texture is then resampled (bicubic) to
the floor's render resolution, twice as fine as the camera, as the
procedural floors are; that adds no detail, it only lets the camera model
integrate over its pixels. The floor is the texture's size: a 2048² texture
is 2.41 m square, a 1024² one 1.20 m; the survey plan is fitted to it
(:func:`._geometry.fitted_plan`).
"""

from __future__ import annotations

import functools
from importlib import resources

import cv2
import numpy as np

from ...errors import UserError
from ._floors import Floor

TEXTURE_MM_PER_PX = 1.175
TEXTURES = {
    "asphalt": "asphalt_02_2k.jpg",
    "wood_planks": "wood_planks_dirt_2k.jpg",
    "glazed_tiles": "blue_floor_tiles_01_1k.jpg",
    "brushed_concrete": "brushed_concrete_1k.jpg",
    "ring_concrete": "anti_slip_concrete_1k.jpg",
    "warehouse_concrete": "warehouse_concrete_1k.png",
}


@functools.lru_cache(maxsize=2)
def load_texture(name: str) -> np.ndarray:
    """The texture photograph ``name`` (a key of :data:`TEXTURES`) as uint8 BGR, read-only."""
    if name not in TEXTURES:
        raise UserError(f"texture {name!r} is unknown; choose one of {', '.join(TEXTURES)}")
    source = resources.files("groundmap.datasets") / "textures" / TEXTURES[name]
    image = cv2.imdecode(np.frombuffer(source.read_bytes(), np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise UserError(f"{source}: not a readable image; reinstall groundmap or restore the file from git")
    image.setflags(write=False)
    return image


def texture_size_mm(name: str) -> tuple[float, float]:
    """``(width, height)`` of floor (mm) the texture ``name`` covers."""
    rows, cols = load_texture(name).shape[:2]
    return cols * TEXTURE_MM_PER_PX, rows * TEXTURE_MM_PER_PX


def render_texture_floor(name: str, *, origin_m: tuple[float, float] = (0.0, 0.0),
                         mm_per_px: float = 0.625) -> Floor:
    """The floor of texture ``name``, resampled to ``mm_per_px``.

    Parameters
    ----------
    name : str
        A key of :data:`TEXTURES`.
    origin_m : (float, float)
        Floor position (m) of the centre of the floor image's pixel (0, 0).
    mm_per_px : float
        Render resolution; keep it at least twice as fine as the camera's.

    Returns
    -------
    Floor
        ``kind`` is the texture's name, ``seed`` 0 (a photograph has none).
    """
    texture = load_texture(name)
    width_mm, height_mm = texture_size_mm(name)
    size = (int(round(width_mm / mm_per_px)), int(round(height_mm / mm_per_px)))
    # Texture pixel centres lie at (i + 0.5)·TEXTURE_MM_PER_PX; cv2.resize keeps the edges aligned.
    image = cv2.resize(texture, size, interpolation=cv2.INTER_CUBIC)
    return Floor(image, width_mm / size[0], float(origin_m[0]), float(origin_m[1]), name, 0)
