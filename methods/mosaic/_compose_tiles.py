"""Compose a mosaic tile by tile: the memory of a band of tiles, never of the whole canvas.

A 10 m × 10 m floor's canvas is 8000 × 8000 px: its feathered sums alone
(complex features, gray, weights) are 1.3 GB, and every frame's features
kept for them 1.5 GB more. Here the canvas is made one tile at a time, in
rows of tiles: a frame is prepared (its gray and features computed from the
survey picture) and warped when the first tile it covers is made, and
dropped after the last, so what is held is the frames over one row of tiles
and one tile per layer. Each finished tile goes to ``write`` (a zarr array's
chunk, or the slice of an in-memory canvas).

The sums per pixel are those of :func:`._compose.compose` in the same frame
order, so the result is the same canvas, bit for bit.
"""

from __future__ import annotations

import concurrent.futures
from collections import Counter, defaultdict
from typing import Callable

import numpy as np
from tqdm import tqdm

from ..._parallel import one_opencv_thread, thread_budget
from .._tiles import TileCanvas, Tiling
from ._compose import WarpedFrame, add_frame, check_mode, finish_feather, frame_roi, frame_transform, warp_frame
from ._memory import return_freed_memory

#: ``prepare(frame) -> (layers, weight)``: the frame's layers (one H×W array each) and its own
#: weight (None: the mode's rectangle).
Prepare = Callable[[int], tuple[list, "np.ndarray | None"]]
#: ``write(y0, x0, tiles)``: the finished tiles (one per layer) whose pixel (0, 0) is canvas (y0, x0).
Write = Callable[[int, int, list], None]


def frame_boxes(placements: np.ndarray, frame_size: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    """Canvas box ``(y0, y1, x0, x1)`` each placed frame is warped into (all 0 when it is off the canvas)."""
    boxes = np.zeros((len(placements), 4), int)
    for k, placement in enumerate(placements):
        roi, _ = frame_roi(frame_transform(placement, frame_size), frame_size, shape)
        if roi is not None:
            boxes[k] = (roi[0].start, roi[0].stop, roi[1].start, roi[1].stop)
    return boxes


def tiles_of(boxes: np.ndarray, tile_px: int) -> dict[tuple[int, int], list[int]]:
    """For every tile (ty, tx) that any box touches, the frames touching it, in frame order."""
    out = defaultdict(list)
    for k, (y0, y1, x0, x1) in enumerate(boxes):
        if y1 <= y0 or x1 <= x0:
            continue
        for ty in range(y0 // tile_px, (y1 - 1) // tile_px + 1):
            for tx in range(x0 // tile_px, (x1 - 1) // tile_px + 1):
                out[(ty, tx)].append(k)
    return out


def compose_tiles(frames: list[int], prepare: Prepare, placements: np.ndarray, shape: tuple[int, int],
                  dtypes: list, write: Write, *, frame_size: tuple[int, int], mode: str = "feather",
                  tile_px: int, desc: str = "compose") -> None:
    """Compose the layers of ``frames`` at ``placements`` onto a canvas of ``shape``, tile by tile.

    Parameters
    ----------
    frames : list of int
        The frames, in the order their sums are made.
    prepare : callable
        ``prepare(frame) -> (layers, weight)``, called once per frame, just
        before the first tile it covers.
    placements : ndarray, shape (len(frames), 3)
        Canvas placement of each frame (no NaN rows).
    shape : (int, int)
        Canvas ``(height, width)``.
    dtypes : list
        The canvas dtype of each layer.
    write : callable
        ``write(y0, x0, tiles)`` for every tile any frame covers, row by row
        of tiles (tiles no frame covers are not written: they stay 0).
    frame_size : (int, int)
        ``(H, W)`` of every frame's layers.
    mode : {"feather", "juxtapose"}
        As for :func:`._compose.compose`.
    tile_px : int
        Side of a tile.
    desc : str
        Progress bar label.
    """
    check_mode(mode)
    boxes = frame_boxes(placements, frame_size, shape)
    tiles = tiles_of(boxes, tile_px)
    left = Counter(k for members in tiles.values() for k in members)   # tiles each frame has still to meet
    kept: dict[int, WarpedFrame | None] = {}

    def warped(k: int) -> WarpedFrame | None:
        layers, weight = prepare(frames[k])
        return warp_frame(layers, placements[k], shape, mode=mode, weight=weight, dtypes=dtypes)

    rows = sorted({ty for ty, _ in tiles})
    # frames are warped on threads of their own, each with OpenCV on one thread: OpenCV splitting a warp
    # over a pool the frames' threads share rounds a few pixels otherwise from one build to the next
    with one_opencv_thread(), concurrent.futures.ThreadPoolExecutor(thread_budget()) as threads, \
            tqdm(total=len(tiles), desc=desc, unit="tile", leave=False, disable=None) as bar:
        for ty in rows:
            row = sorted(tx for t, tx in tiles if t == ty)
            new = sorted({k for tx in row for k in tiles[(ty, tx)]} - kept.keys())
            kept.update(zip(new, threads.map(warped, new)))
            for tx in row:
                y0, x0 = ty * tile_px, tx * tile_px
                size = (min(tile_px, shape[0] - y0), min(tile_px, shape[1] - x0))
                write(y0, x0, _tile(tiles[(ty, tx)], kept, left, (y0, x0), size, dtypes, mode))
                bar.update(1)


def _tile(members: list[int], kept: dict, left: Counter, origin: tuple[int, int], size: tuple[int, int],
          dtypes: list, mode: str) -> list:
    """One tile's layers: the sums of its frames in frame order; a frame is dropped after its last tile."""
    canvases = [np.zeros(size, dtype) for dtype in dtypes]
    weight_sum = np.zeros(size, np.float32)
    for k in members:
        if kept[k] is not None:
            add_frame(canvases, weight_sum, kept[k], mode=mode, origin=origin)
        left[k] -= 1
        if not left[k]:
            del kept[k]
    if mode == "feather":
        finish_feather(canvases, weight_sum)
    return canvases


def compose_map(frames: list[int], prepare: Prepare, placements: np.ndarray, shape: tuple[int, int], *,
                frame_size: tuple[int, int], tiling: Tiling = Tiling()) -> tuple:
    """A map's feathered feature and gray mosaics, composed tile by tile (:func:`compose_tiles`).

    ``prepare(frame)`` gives ``([features, gray], weight)``. They go to a
    :class:`methods._tiles.TileCanvas` of ``tiling``: whole arrays for a small map, tiles in
    a file for a large one (then both are :class:`methods._tiles.TiledArray`).

    Returns
    -------
    features : ndarray or TiledArray
        complex64 or float32, as the features are.
    gray : ndarray or TiledArray
        uint8.
    """
    sample = prepare(frames[0])[0][0]
    dtype = np.complex64 if np.iscomplexobj(sample) else np.float32
    canvas = TileCanvas(shape, {"features": dtype, "gray": np.uint8}, tiling)

    def write(y0: int, x0: int, tiles: list) -> None:
        canvas.write("features", y0, x0, tiles[0])
        canvas.write("gray", y0, x0, np.clip(np.rint(tiles[1]), 0, 255).astype(np.uint8))

    compose_tiles(frames, prepare, placements, shape, [dtype, np.float32], write, frame_size=frame_size,
                  tile_px=canvas.tile_px)
    return_freed_memory()
    arrays = canvas.finish()
    return arrays["features"], arrays["gray"]
