"""Procedural floors: herringbone oak parquet, printed laminate, terrazzo, a plank deck and coarse stone, from a seed.

A floor is rendered at 0.625 mm/px, twice as fine as the simulated camera
(1.25 mm/px), so the camera can anti-alias when it samples it. Floor kinds:

``parquet``
    Solid oak herringbone, 70 × 350 mm planks at ±45°. Every plank is a
    different board: its own tone and hue, ring figure (flat- or
    quarter-sawn), fibres, pores, sometimes knots; thin dark joints between
    planks. Rich, unique texture, as on the thesis's living-room floor.
``laminate``
    Printed wood boards, 1285 × 192 mm in brick bond, greyish and of low
    contrast; only eight different prints, so boards repeat, and V-grooves
    along the long edges. Harder: less texture, and texture that repeats.
``terrazzo``
    Marble and limestone chips of 2–20 mm in cement, ground flat
    (:mod:`._terrazzo`): rich, unique and without a grain direction.
``plank_deck``
    Weathered outdoor decking: 1200 × 140 mm boards of one length in rows,
    butt joints staggered, 5 mm dark gaps between the boards, strong grain
    along the board and few knots. A board turned by half a turn looks like
    a board (the floor is symmetric under a half turn at a view's scale).
``stone``
    Coarse granite-like rock of crystals of four minerals, retouched with a
    soft clone brush (:mod:`._stone`): partial repeats, no exact copy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ...errors import UserError
from ._layouts import PlankLayout, herringbone, local_coordinates, rasterize, strips
from ._noise import smooth_noise
from ._stone import render_stone
from ._terrazzo import render_terrazzo
from ._wood import JointStyle, WoodStyle, render_atlas

FLOOR_KINDS = ("parquet", "laminate", "terrazzo", "plank_deck", "stone")
_TERRAZZO_WEAR = 0.03      # dirt in the pores of the cement, uneven polish

#: Floor rows rendered at a time: a 10 m × 10 m floor (16 000 px wide) then needs ~0.6 GB of
#: per-pixel maps per strip instead of ~40 GB for the whole floor at once.
STRIP_ROWS = 1024


@dataclass(frozen=True)
class FloorKind:
    """Everything that makes a floor family: layout, wood, prints, joints, wear."""

    layout: str                    # "herringbone" or "strips"
    plank_length_mm: float
    plank_width_mm: float
    wood: WoodStyle
    joints: JointStyle
    prints: int = 0                # 0: every plank its own board; else repeating prints
    wear_density: float = 0.04     # large-scale dirt and worn lacquer


KINDS: dict[str, FloorKind] = {
    "parquet": FloorKind("herringbone", 350.0, 70.0, WoodStyle(), JointStyle()),
    "laminate": FloorKind(
        "strips", 1285.0, 192.0,
        WoodStyle(base_bgr=(140.0, 158.0, 172.0), absorb_bgr=(1.15, 1.0, 0.9), tone_sigma=0.03,
                  warmth_sigma=0.02, ring_spacing_mm=(4.0, 9.0), ring_contrast=(0.05, 0.12),
                  quarter_sawn=0.5, ring_wobble_mm=4.0, fibre_contrast=0.025, streak_contrast=0.04,
                  pore_contrast=0.08, pore_fraction=0.04, knots_per_board=0.4, knot_radius_mm=(4.0, 9.0),
                  knot_contrast=0.35, grain_tilt=0.01, print_blur_px=0.8),
        JointStyle(gap_half_width_mm=0.3, gap_density=0.5, bevel_width_mm=1.6, bevel_density=0.35,
                   edge_density=0.0),
        prints=8, wear_density=0.03),
    "plank_deck": FloorKind(
        "strips", 1200.0, 140.0,
        WoodStyle(base_bgr=(112.0, 128.0, 142.0), absorb_bgr=(1.2, 1.05, 0.9), tone_sigma=0.08,
                  warmth_sigma=0.03, ring_spacing_mm=(3.0, 8.0), ring_contrast=(0.15, 0.35),
                  quarter_sawn=0.6, ring_wobble_mm=3.0, fibre_contrast=0.12, streak_contrast=0.10,
                  pore_contrast=0.10, pore_fraction=0.03, knots_per_board=0.15, knot_radius_mm=(3.0, 8.0),
                  knot_contrast=0.6, grain_tilt=0.01),
        JointStyle(gap_half_width_mm=2.5, gap_density=1.6, edge_width_mm=3.0, edge_density=0.15),
        wear_density=0.05),
}


@dataclass(frozen=True)
class Floor:
    """A rendered floor: the truth the simulated camera looks at.

    Attributes
    ----------
    image : numpy.ndarray
        uint8 BGR, rows along floor +y and columns along floor +x.
    mm_per_px : float
    x0_m, y0_m : float
        Floor position (m) of the centre of pixel (0, 0).
    kind : str
    seed : int
    layout : PlankLayout or None
        The planks in image millimetres (for tests and pictures); None for a
        floor made by hand (a flat test card).
    """

    image: np.ndarray
    mm_per_px: float
    x0_m: float
    y0_m: float
    kind: str
    seed: int
    layout: PlankLayout | None = field(default=None, repr=False)

    @property
    def width_mm(self) -> float:
        return self.image.shape[1] * self.mm_per_px

    @property
    def height_mm(self) -> float:
        return self.image.shape[0] * self.mm_per_px

    def to_pixel(self, x_m, y_m):
        """Floor metres → image ``(column, row)`` (pixel centres at integers)."""
        scale = 1000.0 / self.mm_per_px
        return (np.asarray(x_m) - self.x0_m) * scale, (np.asarray(y_m) - self.y0_m) * scale

    def extent_m(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the floor in metres (pixel edges)."""
        half = self.mm_per_px / 2000.0
        return (self.x0_m - half, self.y0_m - half,
                self.x0_m - half + self.width_mm / 1000.0, self.y0_m - half + self.height_mm / 1000.0)


def render_floor(kind: str = "parquet", *, width_mm: float, height_mm: float, mm_per_px: float = 0.625,
                 seed: int = 0, origin_m: tuple[float, float] = (0.0, 0.0)) -> Floor:
    """Render a floor of ``width_mm`` × ``height_mm`` from a seed.

    Parameters
    ----------
    kind : str
        One of :data:`FLOOR_KINDS`.
    width_mm, height_mm : float
        Size of the floor (along floor x and y).
    mm_per_px : float
        Resolution; keep it at least twice as fine as the camera's.
    seed : int
        The same seed, size and resolution give the same floor.
    origin_m : (float, float)
        Floor position (m) of the centre of the image's pixel (0, 0).

    Returns
    -------
    Floor
    """
    if kind not in FLOOR_KINDS:
        raise UserError(f"floor kind {kind!r} is unknown; choose one of {', '.join(FLOOR_KINDS)}")
    if width_mm <= 0 or height_mm <= 0 or mm_per_px <= 0:
        raise UserError(f"floor size {width_mm}×{height_mm} mm at {mm_per_px} mm/px: all must be > 0")
    rng = np.random.default_rng([seed, FLOOR_KINDS.index(kind)])
    # (the 1e-6: a float error in the size must not add a column of pixels)
    shape = (math.ceil(height_mm / mm_per_px - 1e-6), math.ceil(width_mm / mm_per_px - 1e-6))
    if kind == "terrazzo":
        image, layout = render_terrazzo(shape, mm_per_px, rng), None
        _wear(image, _TERRAZZO_WEAR, mm_per_px, rng)
    elif kind == "stone":
        image, layout = render_stone(shape, mm_per_px, rng)[0], None
    else:
        image, layout = _wood_floor(KINDS[kind], shape, width_mm, height_mm, mm_per_px, rng)
    return Floor(image, float(mm_per_px), float(origin_m[0]), float(origin_m[1]), kind, int(seed), layout)


def _wood_floor(spec: FloorKind, shape: tuple[int, int], width_mm: float, height_mm: float, mm_per_px: float,
                rng: np.random.Generator) -> tuple[np.ndarray, PlankLayout]:
    """Planks laid out, each textured from its board (or print), worn; returns the image and the layout."""
    if spec.layout == "herringbone":
        layout = herringbone(width_mm, height_mm, plank_length_mm=spec.plank_length_mm,
                             plank_width_mm=spec.plank_width_mm, rng=rng)
    else:
        layout = strips(width_mm, height_mm, plank_length_mm=spec.plank_length_mm,
                        plank_width_mm=spec.plank_width_mm, rng=rng)
    textures = spec.prints or len(layout)
    atlas = render_atlas(textures, spec.plank_length_mm, spec.plank_width_mm, spec.wood, spec.joints,
                         mm_per_px=mm_per_px, rng=rng)
    texture_of_plank = rng.integers(0, textures, len(layout)) if spec.prints else np.arange(len(layout))
    # A print may be laid either way round (turned by 180°).
    turn = rng.choice([-1.0, 1.0], len(layout)) if spec.prints else np.ones(len(layout))
    image = np.empty((*shape, 3), np.uint8)
    for row0 in range(0, shape[0], STRIP_ROWS):
        _sample_planks(image[row0:row0 + STRIP_ROWS], row0, shape[0], layout, atlas, texture_of_plank, turn,
                       mm_per_px)
    del atlas
    _wear(image, spec.wear_density, mm_per_px, rng)
    return image, layout


def _sample_planks(strip: np.ndarray, row0: int, floor_rows: int, layout: PlankLayout, atlas,
                   texture_of_plank: np.ndarray, turn: np.ndarray, mm_per_px: float) -> None:
    """Fill ``strip`` (floor rows from ``row0``, of ``floor_rows``) with each plank's board from the atlas.

    A strip at a time, so that the per-pixel maps (labels, plank coordinates,
    ~40 bytes a pixel) stay small on a large floor; every pixel depends only
    on its own maps, so the floor is the same as rendered in one piece.
    """
    labels = rasterize(layout, strip.shape[:2], mm_per_px, row0=row0, floor_rows=floor_rows)
    along, across = local_coordinates(layout, labels, mm_per_px, row0=row0)
    index = labels.clip(0)
    del labels
    centres = atlas.centres[texture_of_plank].astype(np.float32)
    scale = (turn / mm_per_px).astype(np.float32)[index]
    along *= scale
    across *= scale
    along += centres[:, 0][index]
    across += centres[:, 1][index]
    del index, scale
    cv2.remap(atlas.image, along, across, cv2.INTER_LINEAR, dst=strip, borderMode=cv2.BORDER_REFLECT)


def _wear(image: np.ndarray, density: float, mm_per_px: float, rng: np.random.Generator) -> None:
    """Darken the floor in place by a smooth field (traffic wear, dirt, uneven lacquer) over ~15 cm."""
    rows, cols = image.shape[:2]
    step = max(1, int(20 / mm_per_px))                       # the field is smooth: draw it coarse
    small = smooth_noise((math.ceil(rows / step), math.ceil(cols / step)), 150 / mm_per_px / step,
                         150 / mm_per_px / step, rng)
    shade = cv2.resize(np.exp(-density * small).astype(np.float32), (cols, rows),
                       interpolation=cv2.INTER_LINEAR)
    for row0 in range(0, rows, STRIP_ROWS):                  # pointwise: strips keep the memory small
        fixed = np.round(shade[row0:row0 + STRIP_ROWS] * 200).astype(np.uint8)   # ≤ 255 while the shade ≤ 1.27
        strip = image[row0:row0 + STRIP_ROWS]
        cv2.multiply(strip, cv2.merge([fixed, fixed, fixed]), dst=strip, scale=1 / 200)
