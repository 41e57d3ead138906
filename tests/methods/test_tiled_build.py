"""Maps built in tiles: every preset builds one and finds a crop on it; a tracking locate reads only its tiles."""

import numpy as np
import pytest

from groundmap import methods
from groundmap.methods._map import GroundMap
from groundmap.methods._tiles import Tiling
from groundmap.methods.core._evidence import NULL_MIN_SIDE
from support.surveys import grid_survey

TILE = 64
IN_TILES = Tiling(tile_px=TILE, lazy_bytes=0)   # a small map built (and read) as a large one is


@pytest.fixture(scope="module")
def survey():
    return grid_survey(seed=2)[0]


def _crop_and_truth(survey, gmap, k, shape=(60, 80)):
    """The centre ``shape`` crop of survey frame ``k`` and its map-pixel centre (the frame's placement)."""
    image = survey.frames[k].image
    h, w = image.shape[:2]
    y0, x0 = (h - shape[0]) // 2, (w - shape[1]) // 2
    crop = image[y0:y0 + shape[0], x0:x0 + shape[1]]
    # the crop's centre sits at the frame's centre moved by the crop's offset (frames are unturned here)
    dx, dy = x0 + (shape[1] - 1) / 2 - (w - 1) / 2, y0 + (shape[0] - 1) / 2 - (h - 1) / 2
    return crop, gmap.placements[k, :2] + (dx, dy)


@pytest.mark.parametrize("name", methods.names())
def test_every_preset_builds_a_map_in_tiles_and_finds_a_crop_on_it(name, survey, tmp_path):
    method = methods.get(name)
    gmap = method.build_map(survey, tiling=IN_TILES)
    gmap.save(tmp_path / "map.gmap")
    loaded = GroundMap.load(tmp_path / "map.gmap", lazy_bytes=0)
    assert loaded.is_tiled() and loaded.features.tile == (TILE, TILE)
    k = 7                                            # a middle frame: its crop is inside the map
    crop, truth = _crop_and_truth(survey, loaded, k)
    estimate = method.locate(loaded, crop)
    assert np.hypot(estimate.x_px - truth[0], estimate.y_px - truth[1]) < 2.0


def test_a_tracking_locate_on_a_tiled_map_reads_only_the_tiles_under_its_window(survey, tmp_path):
    method = methods.get(methods.DEFAULT_METHOD)
    method.build_map(survey, tiling=IN_TILES).save(tmp_path / "map.gmap")
    gmap = GroundMap.load(tmp_path / "map.gmap", lazy_bytes=0)
    rows, cols = gmap.features.tile_grid()
    assert rows * cols >= 30                          # enough tiles that reading all would show
    for k in (4, 7, 11):
        crop, truth = _crop_and_truth(survey, gmap, k)
        near, radius = truth + (2.0, -1.0), 10.0
        gmap.features.cache.clear()
        before = gmap.features.cache.reads
        estimate = method.locate(gmap, crop, near=tuple(near), radius_px=radius)
        assert np.hypot(estimate.x_px - truth[0], estimate.y_px - truth[1]) < 1.0
        # the placements searched (a small window's null widened to NULL_MIN_SIDE by the located
        # rule), with the crop and a margin of a few pixels for sub-pixel refinement
        half_y = (max(2 * radius + 1, NULL_MIN_SIDE) + crop.shape[0]) / 2 + 8
        half_x = (max(2 * radius + 1, NULL_MIN_SIDE) + crop.shape[1]) / 2 + 8
        y0, y1 = max(near[1] - half_y, 0), min(near[1] + half_y, gmap.shape[0] - 1)
        x0, x1 = max(near[0] - half_x, 0), min(near[0] + half_x, gmap.shape[1] - 1)
        under = (int(y1 // TILE) - int(y0 // TILE) + 1) * (int(x1 // TILE) - int(x0 // TILE) + 1)
        assert 0 < gmap.features.cache.reads - before <= under < rows * cols


def test_groundmap_locate_answers_on_a_map_read_in_tiles(survey, tmp_path, capsys):
    import json

    import cv2

    from support.bench import groundmap

    method = methods.get(methods.DEFAULT_METHOD)
    method.build_map(survey, tiling=IN_TILES).save(tmp_path / "map.gmap")
    gmap = GroundMap.load(tmp_path / "map.gmap", lazy_bytes=0)
    crop, truth = _crop_and_truth(survey, gmap, 8)
    cv2.imwrite(str(tmp_path / "crop.png"), crop)
    capsys.readouterr()
    assert groundmap(["locate", "--map", str(tmp_path / "map.gmap"), str(tmp_path / "crop.png"), "--json"]) == 0
    answer = json.loads(capsys.readouterr().out)["results"][0]
    assert np.hypot(answer["x_px"] - truth[0], answer["y_px"] - truth[1]) < 2.0


def test_map_build_tile_px_sets_the_files_tiles_and_nothing_else(survey, tmp_path, capsys):
    from groundmap.datasets import write_session
    from groundmap.methods._tiles import TILE_PX
    from support.bench import groundmap

    write_session(survey, tmp_path / "survey.mcap")
    build = ["map", "build", "--method", "i20_ratio", "--survey", str(tmp_path / "survey.mcap"), "--quiet"]
    assert groundmap([*build, "--out", str(tmp_path / "default.gmap")]) == 0
    assert groundmap([*build, "--tile-px", str(TILE), "--out", str(tmp_path / "small.gmap")]) == 0
    default = GroundMap.load(tmp_path / "default.gmap", lazy_bytes=0)
    small = GroundMap.load(tmp_path / "small.gmap", lazy_bytes=0)
    assert default.features.tile == (TILE_PX, TILE_PX) and small.features.tile == (TILE, TILE)
    assert np.array_equal(np.asarray(small.features), np.asarray(default.features))
    assert np.array_equal(np.asarray(small.gray), np.asarray(default.gray))
    assert np.array_equal(small.placements, default.placements, equal_nan=True)
    capsys.readouterr()
    assert groundmap([*build, "--tile-px", "8", "--out", str(tmp_path / "tiny.gmap")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--tile-px" in err and "at least 16" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "tiny.gmap").exists()



def test_a_method_written_to_build_map_survey_builds_and_refuses_only_a_tile_size_it_cannot_take(
        survey, tmp_path, capsys, monkeypatch):
    """The method contract is ``build_map(survey)``: ``map build`` passes build options only when given."""
    from groundmap.datasets import write_session
    from groundmap.methods import _registry as registry
    from support.bench import groundmap

    base = type(methods.get("i20_ratio"))

    class SurveyOnly(base):
        name = "survey_only"

        def build_map(self, survey):
            return super().build_map(survey)

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    methods.register(SurveyOnly)
    write_session(survey, tmp_path / "survey.mcap")
    build = ["map", "build", "--method", "survey_only", "--survey", str(tmp_path / "survey.mcap"), "--quiet"]
    assert groundmap([*build, "--out", str(tmp_path / "plain.gmap")]) == 0
    assert GroundMap.load(tmp_path / "plain.gmap").method == "survey_only"
    capsys.readouterr()
    assert groundmap([*build, "--tile-px", str(TILE), "--out", str(tmp_path / "tiled.gmap")]) == 2
    err = capsys.readouterr().err.strip()
    assert "survey_only" in err and "--tile-px" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "tiled.gmap").exists()
