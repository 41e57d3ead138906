"""The distribution installs one import name, ``groundmap``, holding every package folder."""

import tomllib
from importlib.metadata import distribution
from pathlib import Path

import groundmap

ROOT = Path(__file__).resolve().parents[1]


def test_groundmap_is_the_only_top_level_name():
    top_level = distribution("groundmap").read_text("top_level.txt").split()
    assert top_level == ["groundmap"]


def test_every_package_folder_is_installed_under_groundmap():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {"groundmap." + ".".join(init.parent.relative_to(ROOT).parts)
               for top in ("bench", "methods", "datasets") for init in (ROOT / top).rglob("__init__.py")}
    assert folders <= listed, f"add to pyproject.toml [tool.setuptools] packages: {sorted(folders - listed)}"


def test_public_api_builds_loads_and_locates_like_the_method(tmp_path):
    from support.surveys import make_survey

    survey = make_survey(columns=3, stops=5, error_px=3, seed=0)
    method = groundmap.get_method("i20_ratio")
    gmap = method.build_map(survey.session)
    gmap.save(tmp_path / "m.gmap")
    loaded = groundmap.load_map(tmp_path / "m.gmap")
    query = survey.crop(300, 250, 120, 160)
    direct, via_api = method.locate(gmap, query), groundmap.locate(loaded, query)
    assert via_api.located and (via_api.x_px, via_api.y_px) == (direct.x_px, direct.y_px)
    listed = groundmap.locate(loaded, query, candidates=3).candidates
    assert len(listed) == 3 and (listed[0].x_px, listed[0].y_px) == (direct.x_px, direct.y_px)
