"""Wood texture: growth rings, fibres, pores, knots and joints, one board at a time.

Every board is drawn in its own frame (x along the grain, origin at the
board's centre) into a slot of an atlas; the floor then samples the atlas
through each plank's placement (see :mod:`datasets.synthetic._floors`). The
slots are drawn a band at a time with numpy broadcasting, on two threads
(numpy releases the GIL in its array loops).

The model follows how a board is cut from a log. The growth rings are
cylinders around the pith; a board's face cuts them at depth ``d`` from the
pith, so the ring seen at a point is ``r = sqrt((b − b0)² + d²)``, with ``b``
across the board and ``b0`` where the pith lies across it. A flat-sawn
board (pith under the middle, ``d`` large and slowly changing along the
board as the log tapers) shows the arches ("cathedrals") of oak parquet; a
quarter-sawn one (pith far to the side) shows straight parallel stripes.
Rings are not perfect cylinders: a smooth random wobble is added to ``r``,
and knots push the rings aside. Colour follows Beer–Lambert: darker wood
(latewood, knots) absorbs blue more than red, so it looks warmer. The dark
joint between two planks is drawn at each board's edge, half on either side.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

from ._noise import smooth_noise


@dataclass(frozen=True)
class WoodStyle:
    """The look of one kind of wood (or printed wood); ranges are drawn per board.

    Contrasts are optical densities: a density D darkens a channel by
    ``exp(-D · absorb)``, so 0.1 is about 10% darker.
    """

    base_bgr: tuple[float, float, float] = (96.0, 146.0, 196.0)   # lacquered light oak, earlywood
    absorb_bgr: tuple[float, float, float] = (1.45, 1.05, 0.75)   # blue absorbs most: warmer when dark
    tone_sigma: float = 0.12          # board-to-board lightness (boards from different trees)
    warmth_sigma: float = 0.06        # board-to-board hue (red against blue)
    ring_spacing_mm: tuple[float, float] = (2.5, 6.0)
    ring_contrast: tuple[float, float] = (0.20, 0.50)
    quarter_sawn: float = 0.35        # fraction of boards with straight stripes
    ring_wobble_mm: float = 2.5       # how far rings stray from perfect cylinders
    grain_tilt: float = 0.03          # grain run-out against the board edge (radians, at most)
    fibre_contrast: float = 0.07      # fine streaks along the grain
    streak_contrast: float = 0.08     # broad streaks (mineral lines, colour bands)
    pore_contrast: float = 0.35       # oak's open earlywood pores
    pore_fraction: float = 0.06
    knots_per_board: float = 0.3
    knot_radius_mm: tuple[float, float] = (2.5, 7.0)
    knot_contrast: float = 1.0
    print_blur_px: float = 0.0        # printed wood (laminate) is slightly soft


@dataclass(frozen=True)
class JointStyle:
    """Dark lines where boards meet (optical densities, widths in mm)."""

    gap_half_width_mm: float = 0.45  # the joint: dirt and shadow in the gap, half on each board
    gap_density: float = 0.9
    bevel_width_mm: float = 0.0      # V-groove along the long edges (laminate)
    bevel_density: float = 0.0
    edge_width_mm: float = 1.5       # slightly darker, worn board edges
    edge_density: float = 0.06


@dataclass(frozen=True)
class WoodAtlas:
    """Board textures side by side.

    Attributes
    ----------
    image : numpy.ndarray
        uint8 BGR atlas; slot ``i`` holds board ``i`` with the grain along x.
    centres : numpy.ndarray
        (N, 2) atlas pixel ``(column, row)`` of each board's centre.
    mm_per_px : float
    """

    image: np.ndarray
    centres: np.ndarray
    mm_per_px: float


@dataclass(frozen=True)
class _Boards:
    """Per-board random parameters, drawn once so that banding cannot change them."""

    pith_across: np.ndarray
    pith_depth: np.ndarray
    tilt_across: np.ndarray
    tilt_depth: np.ndarray
    spacing: np.ndarray
    ring_phase: np.ndarray
    ring_contrast: np.ndarray
    tone: np.ndarray
    warmth: np.ndarray
    knots: np.ndarray        # (K, 4): board, along (mm), across (mm), radius (mm)


def _draw_boards(n: int, length_mm: float, width_mm: float, style: WoodStyle,
                 rng: np.random.Generator) -> _Boards:
    quarter = rng.random(n) < style.quarter_sawn
    side = rng.choice([-1.0, 1.0], n)
    tilt = style.grain_tilt
    counts = rng.poisson(style.knots_per_board, n)
    board = np.repeat(np.arange(n), counts)
    knots = np.stack([board, rng.uniform(-0.42, 0.42, board.size) * length_mm,
                      rng.uniform(-0.35, 0.35, board.size) * width_mm,
                      rng.uniform(*style.knot_radius_mm, board.size)], axis=1)
    return _Boards(
        pith_across=np.where(quarter, side * rng.uniform(80, 250, n), rng.uniform(-0.6, 0.6, n) * width_mm),
        pith_depth=np.where(quarter, rng.uniform(0, 40, n), rng.uniform(30, 150, n)),
        tilt_across=rng.uniform(-tilt, tilt, n),
        tilt_depth=np.where(quarter, rng.uniform(-0.02, 0.02, n), rng.uniform(-0.09, 0.09, n)),
        spacing=rng.uniform(*style.ring_spacing_mm, n),
        ring_phase=rng.uniform(0, 2 * math.pi, n),
        ring_contrast=rng.uniform(*style.ring_contrast, n),
        tone=rng.normal(0.0, style.tone_sigma, n),
        warmth=rng.normal(0.0, style.warmth_sigma, n),
        knots=knots.reshape(-1, 4))


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    t *= t * (3.0 - 2.0 * t)
    return t


def render_atlas(n: int, length_mm: float, width_mm: float, style: WoodStyle, joints: JointStyle, *,
                 mm_per_px: float, rng: np.random.Generator, threads: int = 2) -> WoodAtlas:
    """Draw ``n`` different boards of ``length_mm`` × ``width_mm``.

    Parameters
    ----------
    n : int
        Number of distinct boards (one per plank for real wood, a handful of
        repeating prints for laminate).
    length_mm, width_mm : float
        Board size; each slot has a 4-pixel margin of joint colour around it.
    style : WoodStyle
    joints : JointStyle
    mm_per_px : float
        Resolution of the atlas (the floor's).
    rng : numpy.random.Generator
    threads : int
        Bands drawn at once; the result does not depend on it.

    Returns
    -------
    WoodAtlas
    """
    pad = 4
    slot_rows = math.ceil(width_mm / mm_per_px) + 2 * pad
    slot_cols = math.ceil(length_mm / mm_per_px) + 2 * pad
    grid_cols = max(1, round(math.sqrt(n * slot_rows / slot_cols)))
    grid_rows = math.ceil(n / grid_cols)
    boards = _draw_boards(n, length_mm, width_mm, style, rng)
    band_rows = max(1, math.ceil(4_000_000 / (slot_rows * slot_cols * grid_cols)))
    bands = [(start, min(grid_rows, start + band_rows)) for start in range(0, grid_rows, band_rows)]
    seeds = rng.spawn(len(bands))
    image = np.empty((grid_rows * slot_rows, grid_cols * slot_cols, 3), np.uint8)
    geometry = (slot_rows, slot_cols, grid_cols, length_mm, width_mm, mm_per_px)

    def draw(band: int) -> None:
        start, stop = bands[band]
        image[start * slot_rows:stop * slot_rows] = _draw_band(
            start, stop, geometry, boards, style, joints, seeds[band])

    with ThreadPoolExecutor(max(1, threads)) as pool:
        list(pool.map(draw, range(len(bands))))
    if style.print_blur_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), style.print_blur_px)
    slot = np.arange(n)
    centres = np.stack([(slot % grid_cols) * slot_cols + (slot_cols - 1) / 2,
                        (slot // grid_cols) * slot_rows + (slot_rows - 1) / 2], axis=1)
    return WoodAtlas(image, centres.astype(np.float64), mm_per_px)


def _draw_band(start: int, stop: int, geometry: tuple, boards: _Boards, style: WoodStyle,
               joints: JointStyle, rng: np.random.Generator) -> np.ndarray:
    """BGR pixels of the slot rows ``start:stop`` of the atlas."""
    slot_rows, slot_cols, grid_cols, length_mm, width_mm, mm_per_px = geometry
    n = len(boards.spacing)
    rows = stop - start
    shape2d = (rows * slot_rows, grid_cols * slot_cols)
    shape4d = (rows, slot_rows, grid_cols, slot_cols)
    first = start * grid_cols

    def per_slot(values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        full = np.full(rows * grid_cols, fill, np.float32)
        chunk = values[first:first + rows * grid_cols]
        full[:len(chunk)] = chunk
        return full.reshape(rows, 1, grid_cols, 1)

    along = ((np.arange(slot_cols, dtype=np.float32) - (slot_cols - 1) / 2) * mm_per_px).reshape(1, 1, 1, -1)
    across = ((np.arange(slot_rows, dtype=np.float32) - (slot_rows - 1) / 2) * mm_per_px).reshape(1, -1, 1, 1)
    px = 1.0 / mm_per_px

    radius = (across - per_slot(boards.pith_across)) - per_slot(boards.tilt_across) * along
    radius *= radius
    radius += np.square(per_slot(boards.pith_depth) + per_slot(boards.tilt_depth) * along)
    np.sqrt(radius, out=radius)
    radius += style.ring_wobble_mm * smooth_noise(shape2d, 50 * px, 8 * px, rng).reshape(shape4d)
    in_band = (boards.knots[:, 0] >= first) & (boards.knots[:, 0] < min(n, first + rows * grid_cols))
    knots = boards.knots[in_band]
    push, knot_density = _knots(knots, first, shape4d, mm_per_px, boards.spacing)
    radius += push.reshape(shape4d)
    del push
    radius /= per_slot(boards.spacing, fill=1.0)
    radius += 0.3 * np.sin(radius * np.float32(2 * math.pi / 7.3) + per_slot(boards.ring_phase))  # uneven years
    radius -= np.floor(radius)
    latewood = _smoothstep(0.45, 0.97, radius)
    del radius

    density = latewood * per_slot(boards.ring_contrast)
    density += per_slot(boards.tone)
    density += style.fibre_contrast * smooth_noise(shape2d, 5 * px, 0.45 * px, rng).reshape(shape4d)
    density += style.streak_contrast * smooth_noise(shape2d, 35 * px, 2 * px, rng).reshape(shape4d)
    pores = smooth_noise(shape2d, 1.6 * px, 0.35 * px, rng)
    threshold = float(np.quantile(pores.ravel()[::97], 1 - style.pore_fraction))
    pores -= threshold
    pores *= 2.0
    np.clip(pores, 0, 1, out=pores)
    latewood -= 1.0
    latewood *= -style.pore_contrast
    density += pores.reshape(shape4d) * latewood
    del pores, latewood
    density += style.knot_contrast * knot_density.reshape(shape4d)
    density += _joint_density(along, across, length_mm, width_mm, joints)

    return _colour(density, per_slot(boards.warmth), style).reshape(shape2d + (3,))


def _colour(density: np.ndarray, warmth: np.ndarray, style: WoodStyle) -> np.ndarray:
    """BGR uint8 of optical ``density`` (Beer–Lambert per channel), warmer or cooler per board."""
    image = np.empty(density.shape + (3,), np.uint8)
    channel_density = np.empty_like(density)
    for channel, (base, absorb, hue) in enumerate(zip(style.base_bgr, style.absorb_bgr, (1, 0, -1))):
        np.multiply(density, -absorb * (1 + hue * warmth), out=channel_density)
        np.exp(channel_density, out=channel_density)
        channel_density *= base
        np.clip(channel_density, 0, 255, out=channel_density)
        image[..., channel] = channel_density
    return image


def _joint_density(along: np.ndarray, across: np.ndarray, length_mm: float, width_mm: float,
                   joints: JointStyle) -> np.ndarray:
    """Optical density of joints, grooves and worn edges from the distance to the board's edges."""
    to_side = width_mm / 2 - np.abs(across)     # long edges, (1, rows, 1, 1)
    to_end = length_mm / 2 - np.abs(along)      # short edges, (1, 1, 1, cols)
    to_edge = np.minimum(to_side, to_end).clip(0)
    density = joints.gap_density * np.exp(-(to_edge / joints.gap_half_width_mm) ** 2)
    if joints.edge_density:
        density += joints.edge_density * np.exp(-to_edge / joints.edge_width_mm)
    if joints.bevel_density:
        density += joints.bevel_density * (to_side.clip(0) < joints.bevel_width_mm)
    return density.astype(np.float32)


def _knots(knots: np.ndarray, first_board: int, shape4d: tuple, mm_per_px: float,
           spacing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ring displacement (mm) and optical density of the knots of one band, drawn in small windows.

    A knot is a branch cut across: a dark elliptical core (longer along the
    grain) with its own tight rings and a darker rim, around which the trunk's
    rings bulge.
    """
    _, slot_rows, grid_cols, slot_cols = shape4d
    push = np.zeros((shape4d[0] * slot_rows, grid_cols * slot_cols), np.float32)
    density = np.zeros_like(push)
    for board, along_mm, across_mm, radius in knots:
        slot = int(board) - first_board
        centre_col = (slot % grid_cols) * slot_cols + (slot_cols - 1) / 2 + along_mm / mm_per_px
        centre_row = (slot // grid_cols) * slot_rows + (slot_rows - 1) / 2 + across_mm / mm_per_px
        slot_r0, slot_c0 = (slot // grid_cols) * slot_rows, (slot % grid_cols) * slot_cols
        reach = int(6 * radius / mm_per_px) + 2
        r0, r1 = max(slot_r0, int(centre_row) - reach), min(slot_r0 + slot_rows, int(centre_row) + reach)
        c0, c1 = max(slot_c0, int(centre_col) - reach), min(slot_c0 + slot_cols, int(centre_col) + reach)
        rows = (np.arange(r0, r1, dtype=np.float32)[:, None] - centre_row) * mm_per_px
        cols = (np.arange(c0, c1, dtype=np.float32)[None, :] - centre_col) * mm_per_px
        d = np.sqrt((cols / 1.6) ** 2 + rows ** 2) / radius          # 1 at the knot's edge
        push[r0:r1, c0:c1] += 2.2 * spacing[int(board)] * np.exp(-(d / 2.2) ** 2)
        core = 1.0 - _smoothstep(0.85, 1.05, d)
        inner_rings = 0.5 + 0.5 * np.cos(2 * math.pi * d * radius / 0.9)
        density[r0:r1, c0:c1] += core * (0.45 + 0.25 * inner_rings) + 0.5 * np.exp(-((d - 1.0) / 0.12) ** 2)
    return push, density
