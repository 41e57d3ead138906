"""A map built in bounded memory: composed tile by tile, pairs from a spatial index, features streamed.

Each is checked against the way it was done before (the whole canvas at
once, every pair of frames tried, every frame's features held): the same
mosaic, the same pairs, the same registrations.
"""

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from groundmap import methods
from groundmap.datasets.synthetic._drive_sessions import drive_floor, drive_session
from groundmap.datasets.synthetic._drives import serpentine_drive
from groundmap.methods._map import GroundMap
from groundmap.methods._tiles import TiledArray, Tiling
from groundmap.methods.core._features import i20_ratio, to_gray
from groundmap.methods.mosaic._compose import compose, feather_weights
from groundmap.methods.mosaic._compose_tiles import compose_tiles
from groundmap.methods.mosaic._frame_stream import Prepared, PreparedFrames, register_streamed
from groundmap.methods.mosaic._free_path import footprint, free_pairs
from groundmap.methods.mosaic._options import MosaicRun
from groundmap.methods.mosaic._pipeline import mosaic_global
from groundmap.methods.mosaic._sequential import frames_in_use
from groundmap.methods.mosaic._survey_pairs import Pair, _kind, _overlap_fraction, overlapping_pairs
from support.surveys import GRID_PLAN as PLAN
from support.surveys import grid_survey


def _frames(count, size, seed, complex_=False):
    rng = np.random.default_rng(seed)
    images = [cv2.GaussianBlur(rng.standard_normal(size).astype(np.float32), (0, 0), 1.5) for _ in range(count)]
    if complex_:
        images = [(im + 1j * im[::-1]).astype(np.complex64) for im in images]
    placements = np.column_stack([rng.uniform(80, 420, count), rng.uniform(60, 300, count),
                                  rng.uniform(-0.3, 0.3, count)])
    placements[::4, 2] = 0.0                 # some frames unturned, at whole pixels (nearest-pixel warp)
    placements[::4, :2] = np.round(placements[::4, :2]) + 0.5
    return images, placements


@pytest.mark.parametrize("mode, complex_, tile_px", [("feather", True, 37), ("feather", False, 64),
                                                     ("juxtapose", False, 50)])
def test_tile_by_tile_compose_equals_the_whole_canvas(mode, complex_, tile_px):
    images, placements = _frames(12, (60, 80), seed=4, complex_=complex_)
    shape = (380, 520)
    weights = [feather_weights(np.ones(im.shape, bool)) for im in images] if mode == "feather" else None
    whole, _ = compose(images, placements, shape, mode=mode, weights=weights)
    canvas, written = np.zeros(shape, whole.dtype), []

    def write(y0, x0, tiles):
        written.append((y0, x0))
        canvas[y0:y0 + tiles[0].shape[0], x0:x0 + tiles[0].shape[1]] = tiles[0]

    compose_tiles(list(range(12)), lambda k: ([images[k]], None if weights is None else weights[k]), placements,
                  shape, [whole.dtype], write, frame_size=(60, 80), mode=mode, tile_px=tile_px)
    assert len(written) == len(set(written))          # every tile written once (a zarr chunk is)
    assert np.abs(whole).max() > 0.1
    np.testing.assert_allclose(canvas, whole, rtol=0, atol=1e-6)


def _same_maps(whole: GroundMap, tiled: GroundMap) -> None:
    assert not whole.is_tiled() and tiled.is_tiled()
    assert np.array_equal(whole.placements, tiled.placements, equal_nan=True)
    np.testing.assert_allclose(np.asarray(tiled.features), whole.features, rtol=0, atol=1e-6)
    assert np.array_equal(np.asarray(tiled.gray), whole.gray)


def test_a_map_composed_into_tiles_equals_the_one_composed_whole(tmp_path):
    survey, _ = grid_survey(seed=3)
    method = methods.get("i20_ratio_global")
    whole = method.build_map(survey)
    tiled = method.build_map(survey, tiling=Tiling(tile_px=64, lazy_bytes=0))
    assert tiled.features.tile == (64, 64)
    scratch = tiled.features.path
    tiled.save(tmp_path / "tiled.gmap")
    loaded = GroundMap.load(tmp_path / "tiled.gmap", lazy_bytes=0)
    _same_maps(whole, tiled)
    _same_maps(whole, loaded)
    assert whole.meta["mosaic"]["pairs"] == tiled.meta["mosaic"]["pairs"]
    del tiled
    import gc

    gc.collect()
    assert not __import__("os").path.exists(scratch)   # the build's scratch file goes with its map


def test_a_free_path_map_composed_into_tiles_equals_the_one_composed_whole():
    floor, area = drive_floor(plan=type(PLAN)(columns=3, stops=4), seed=3)
    session = drive_session(serpentine_drive(area, seed=3), floor, seed=3)
    options = MosaicRun(false_match_rate=0.05, null_samples=40)
    whole = mosaic_global(session, i20_ratio, options=options)
    tiled = mosaic_global(session, i20_ratio, options=replace(options, tiling=Tiling(tile_px=96, lazy_bytes=0)))
    assert isinstance(tiled.features, TiledArray) and len(session) > 10
    np.testing.assert_allclose(np.asarray(tiled.features), whole.features, rtol=0, atol=1e-6)
    assert np.array_equal(np.asarray(tiled.gray), whole.gray)


def _every_pair(centres, columns, plan, frame_size, *, min_pair_overlap, stop_search_px, column_search_px):
    """The pairs as they were listed before the spatial index: every pair of used frames tried."""
    successive = {(a, b) for col in columns for a, b in zip(col, col[1:])}
    used = [i for col in columns for i in col]
    pairs = []
    for k, a in enumerate(used):
        for b in used[k + 1:]:
            offset = centres[b] - centres[a]
            share = _overlap_fraction(offset, frame_size)
            if share >= min_pair_overlap or ((a, b) in successive and share > 0):
                kind = _kind(plan, a, b)
                pairs.append(Pair(a, b, kind, (float(offset[0]), float(offset[1])),
                                  stop_search_px if kind == "stop" else column_search_px))
    return pairs


@pytest.mark.parametrize("every_other", [False, True])
def test_the_spatial_index_lists_the_pairs_every_pair_tried_lists(every_other):
    plan = type(PLAN)(columns=7, stops=12)
    rng = np.random.default_rng(2)
    centres = np.array([[p.x_m, p.y_m] for p in map(plan.nominal_pose, range(len(plan)))]) * 800
    centres += rng.normal(0, 6, centres.shape)          # recorded poses, not the plan's
    columns = frames_in_use(plan, every_other)
    options = {"min_pair_overlap": 0.1, "stop_search_px": 16, "column_search_px": 24}
    found = overlapping_pairs(centres, columns, plan, (240, 320), **options)
    assert len(found) > 1.5 * sum(map(len, columns))
    assert found == _every_pair(centres, columns, plan, (240, 320), **options)


def test_the_spatial_index_lists_the_free_path_pairs_every_pair_tried_lists():
    rng = np.random.default_rng(7)
    centres = np.cumsum(rng.normal(0, 60, (150, 2)), axis=0)   # a random walk that crosses itself
    yaws = rng.uniform(-np.pi, np.pi, 150)
    options = {"min_pair_overlap": 0.1, "base_search_px": 10, "drift": 0.02, "max_search_px": 96}
    found = free_pairs(centres, yaws, (240, 320), **options)
    corners = [footprint(c, y, (240, 320)) for c, y in zip(centres, yaws)]
    expected = set()
    for a in range(150):
        for b in range(a + 1, 150):
            share = cv2.intersectConvexConvex(corners[a], corners[b])[0] / (240 * 320)
            if share >= 0.1 or (b == a + 1 and share > 0):
                expected.add((a, b))
    assert [(p.a, p.b) for p in found] == sorted(expected) and len(found) > 150


def test_streamed_pairs_hold_about_two_columns_of_frames_and_answer_in_pair_order():
    plan = type(PLAN)(columns=6, stops=10)
    centres = np.array([[p.x_m, p.y_m] for p in map(plan.nominal_pose, range(len(plan)))]) * 800
    columns = frames_in_use(plan, False)
    pairs = overlapping_pairs(centres, columns, plan, (240, 320), min_pair_overlap=0.1, stop_search_px=16,
                              column_search_px=24)
    prepared = []

    def prepare(frame):
        prepared.append(frame)
        return Prepared(np.full((4, 4), frame, np.float32), np.ones((4, 4), bool))

    frames = PreparedFrames(prepare)
    answers = register_streamed(pairs, frames, lambda fa, fb, nominal, search, **kw: (fa[0, 0], fb[0, 0], nominal),
                                {}, desc="pairs", chunk=8)
    assert answers == [(p.a, p.b, p.nominal) for p in pairs]
    assert frames.peak_kept <= 2 * plan.stops + 8 < len(plan)
    assert len(prepared) == len(set(prepared)) == len(plan)    # each frame prepared once here


def test_registrations_streamed_are_the_registrations_of_all_frames_held():
    survey, _ = grid_survey(seed=1)
    from groundmap.methods.mosaic._pair_pool import map_pairs
    from groundmap.methods.mosaic._pair_registration import register_pair

    centres = np.array([[f.pose.x_m, f.pose.y_m] for f in survey.frames]) * 800
    columns = frames_in_use(PLAN, False)
    pairs = overlapping_pairs(centres, columns, PLAN, (120, 160), min_pair_overlap=0.1, stop_search_px=8,
                              column_search_px=8)
    feats = {k: i20_ratio(to_gray(f.image)) for k, f in enumerate(survey.frames)}
    mask = np.ones((120, 160), bool)
    held = map_pairs(register_pair, [(p.a, p.b, p.nominal, p.search_px) for p in pairs], feats, mask, {},
                     desc="pairs")
    frames = PreparedFrames(lambda k: Prepared(i20_ratio(to_gray(survey.frames[k].image)), mask))
    assert register_streamed(pairs, frames, register_pair, {}, desc="pairs", chunk=5) == held
    assert math.isfinite(held[0].score) and held[0].score > 0.5
