"""Maps in tiles: format version 2, lazy tiles with a bounded cache, old files, windowed search."""

import io
import json
import zipfile

import cv2
import numpy as np
import pytest

from groundmap.errors import UserError
from groundmap.methods._map import GroundMap
from groundmap.methods._tiles import TILE_PX, TileCache, TiledArray
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.core._search import MapSearcher
from groundmap.methods.core._tiled_search import TiledSearcher
from support.bench import groundmap


def _texture(shape, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), 2.0)


@pytest.fixture(scope="module")
def small_map():
    gray = np.clip(128 + 40 * _texture((1100, 1300)), 0, 255).astype(np.uint8)
    features = i20_ratio(gray.astype(np.float32))
    placements = np.array([[300.0, 200.0, 0.0], [np.nan, np.nan, np.nan], [800.0, 700.0, 0.01]])
    return GroundMap(features=features, gray=gray, placements=placements, frame_poses=placements * 1e-3,
                     frame_size=(240, 320), mm_per_px=1.25, method="i20_ratio", config={"coarse_levels": 2},
                     extras={"kept": np.arange(5, dtype=np.int64)}, meta={"build_s": 1.5, "plan": {"columns": 2}})


def _same(a: GroundMap, b: GroundMap) -> None:
    assert np.array_equal(np.asarray(a.features), np.asarray(b.features))
    assert np.array_equal(np.asarray(a.gray), np.asarray(b.gray))
    assert np.array_equal(a.placements, b.placements, equal_nan=True)
    assert (a.meta, a.config, a.method, tuple(a.frame_size)) == (b.meta, b.config, b.method, tuple(b.frame_size))
    assert a.extras.keys() == b.extras.keys() and all(np.array_equal(a.extras[k], b.extras[k]) for k in a.extras)


def test_a_saved_map_loads_whole_when_small_and_in_tiles_when_large(small_map, tmp_path):
    path = tmp_path / "m.gmap"
    small_map.save(path)
    whole = GroundMap.load(path)
    assert isinstance(whole.features, np.ndarray) and not whole.is_tiled()
    _same(small_map, whole)
    tiled = GroundMap.load(path, lazy_bytes=0)
    assert tiled.is_tiled() and isinstance(tiled.gray, TiledArray)
    _same(small_map, tiled)
    f = small_map.features
    for key in [(slice(100, 700), slice(50, 1200, 3)), (slice(None), 7), (5, slice(None)), (-1, -2),
                (slice(500, 530), slice(1250, 2000))]:
        assert np.array_equal(tiled.features[key], f[key]), key


def test_a_region_reads_only_its_tiles_and_the_cache_stays_bounded(small_map, tmp_path):
    path = tmp_path / "m.gmap"
    small_map.save(path)
    tiled = GroundMap.load(path, lazy_bytes=0)
    cache = tiled.features.cache
    tiled.features[TILE_PX - 10:TILE_PX + 10, 10:40]          # straddles two tile rows, one column
    assert cache.reads == 2
    tiled.features[TILE_PX - 5:TILE_PX + 5, 20:30]            # the same tiles: from the cache
    assert cache.reads == 2
    small = TileCache(max_bytes=3 * TILE_PX * TILE_PX * 8)    # three complex64 tiles
    array = TiledArray(tiled.features._array, small, "features", path)
    np.asarray(array[:, :])                                   # every tile once
    assert small.reads == 9 and small.bytes <= small.max_bytes


def test_a_version_1_file_still_loads_and_converts(small_map, tmp_path):
    old = tmp_path / "old.gmap"
    header = {"format": "groundmap-map", "version": 1, "method": small_map.method, "config": small_map.config,
              "mm_per_px": small_map.mm_per_px, "frame_size": list(small_map.frame_size),
              "meta": small_map.meta, "extras": sorted(small_map.extras)}
    arrays = {"features": small_map.features, "gray": small_map.gray, "placements": small_map.placements,
              "frame_poses": small_map.frame_poses, **{f"extra_{k}": v for k, v in small_map.extras.items()}}
    with zipfile.ZipFile(old, "w") as zf:
        zf.writestr("header.json", json.dumps(header))
        for name, values in arrays.items():
            buffer = io.BytesIO()
            np.save(buffer, values)
            zf.writestr(f"{name}.npy", buffer.getvalue())
    _same(small_map, GroundMap.load(old))
    new = tmp_path / "new.gmap"
    assert groundmap(["map", "convert", str(old), str(new)]) == 0
    assert "zarr.json" in zipfile.ZipFile(new).namelist()
    _same(small_map, GroundMap.load(new, lazy_bytes=0))
    assert groundmap(["map", "convert", str(old), str(new)]) == 2          # exists: needs --force


def test_a_newer_or_foreign_file_is_one_clear_error(small_map, tmp_path):
    path = tmp_path / "m.gmap"
    small_map.save(path)
    with zipfile.ZipFile(path, "a") as zf:
        attrs = json.loads(zf.read("zarr.json"))
    attrs["attributes"]["version"] = 99
    newer = tmp_path / "newer.gmap"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(newer, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, json.dumps(attrs) if name == "zarr.json" else src.read(name))
    with pytest.raises(UserError, match="version 99 is not one of"):
        GroundMap.load(newer)
    foreign = tmp_path / "foreign.gmap"
    with zipfile.ZipFile(foreign, "w") as zf:
        zf.writestr("hello.txt", "hi")
    with pytest.raises(UserError, match="not a groundmap map file"):
        GroundMap.load(foreign)


def test_windowed_search_of_the_tiles_finds_what_the_whole_map_finds(small_map, tmp_path):
    path = tmp_path / "m.gmap"
    small_map.save(path)
    tiled = GroundMap.load(path, lazy_bytes=0)
    searcher, whole = TiledSearcher(tiled.features), MapSearcher(small_map.features)
    x, y = 611, 497                                           # a crop across four tiles
    template = small_map.features[y:y + 120, x:x + 160]
    for window in [(x - 10, y - 7, x + 10, y + 13), (x - 60, y - 60, x + 60, y + 60), (0, 0, x + 3, y + 2)]:
        found, expected = searcher.locate(template, window=window), whole.locate(template, window=window,
                                                                                 coarse=False)
        assert (found.ix, found.iy) == (x, y) == (expected.ix, expected.iy)
        assert found.x == pytest.approx(expected.x, abs=1e-3) and found.score == pytest.approx(expected.score, abs=1e-5)
    climbed = searcher.climb(template[::3, ::3], found.shifted(2, -1), stride=3)
    assert (climbed.ix, climbed.iy) == (x, y)
    assert tiled.features.cache.reads == 4                    # only the tiles under the windows
    with pytest.raises(UserError, match="needs a window"):
        searcher.locate(template)


@pytest.fixture(scope="module")
def parquet_gray() -> np.ndarray:
    """A parquet floor at the camera's 1.25 mm/px, gray."""
    from groundmap.datasets.synthetic._floors import render_floor

    floor = render_floor("parquet", width_mm=1300, height_mm=1100, seed=2)
    return cv2.cvtColor(cv2.resize(floor.image, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA),
                        cv2.COLOR_BGR2GRAY)


def test_the_place_index_votes_for_the_true_place_of_a_crop(parquet_gray):
    from groundmap.methods.plugins._place_index import PlaceIndex, map_keypoints

    gray = parquet_gray
    index = PlaceIndex(map_keypoints(gray))
    rng = np.random.default_rng(1)
    hits = 0
    for x, y in [(100, 80), (600, 400), (850, 600), (300, 700)]:
        crop = gray[y:y + 120, x:x + 160].astype(np.float32) * 0.9 + 10 + rng.normal(0, 3, (120, 160))
        windows = index.windows(crop)
        hits += bool(windows) and windows[0][0] <= x <= windows[0][2] and windows[0][1] <= y <= windows[0][3]
    assert hits == 4
    assert index.windows(np.full((120, 160), 128.0)) == []        # no texture, no vote


def test_global_search_config_is_checked():
    from groundmap import methods

    with pytest.raises(UserError, match="global_search='everywhere'"):
        methods.get("i20_ratio", global_search="everywhere")


def test_a_global_locate_through_the_index_gives_the_whole_map_answer(parquet_gray, tmp_path):
    from groundmap import methods

    gray = parquet_gray
    placements = np.array([[400.0, 300.0, 0.0], [600.0, 500.0, 0.0]])
    gmap = GroundMap(features=i20_ratio(gray.astype(np.float32)), gray=gray, placements=placements,
                     frame_poses=placements * 1.25e-3, frame_size=(240, 320), mm_per_px=1.25, method="i20_ratio")
    path = tmp_path / "m.gmap"
    gmap.save(path)
    tiled = GroundMap.load(path, lazy_bytes=0)
    whole, auto = methods.get("i20_ratio", global_search="whole"), methods.get("i20_ratio")
    for x, y in [(150, 90), (700, 520)]:
        crop = gray[y:y + 120, x:x + 160]
        expected, found = whole.locate(gmap, crop), auto.locate(tiled, crop)
        assert auto.uses_index(tiled) and not auto.uses_index(gmap)
        assert (found.x_px, found.y_px) == pytest.approx((expected.x_px, expected.y_px), abs=1e-3)
        assert (found.x_px, found.y_px) == pytest.approx((x + 79.5, y + 59.5), abs=0.05)
