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
               for top in ("bench", "cli", "methods", "datasets") for init in (ROOT / top).rglob("__init__.py")}
    assert folders <= listed, f"add to pyproject.toml [tool.setuptools] packages: {sorted(folders - listed)}"


def test_each_package_exports_a_few_names_and_keeps_its_other_modules_private():
    import importlib

    inits = [init for init in sorted(ROOT.glob("*/**/__init__.py"))
             if init.parent.relative_to(ROOT).parts[0] in ("bench", "cli", "methods", "datasets")]
    assert len(inits) >= 4, "no package folders found"
    for init in inits:
        folder = init.parent.relative_to(ROOT)
        package = importlib.import_module("groundmap." + ".".join(folder.parts))
        assert 0 < len(package.__all__) <= 20, f"{folder}: export a few public names in __all__"
        for name in package.__all__:
            assert getattr(package, name) is not None, f"{folder}: __all__ names {name}, which it does not define"
        public = [m.name for m in init.parent.glob("*.py") if m.name != "__init__.py" and not m.name.startswith("_")]
        assert not public, f"{folder}: a module outside __all__ is private: rename {public} with a leading _"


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


def test_the_root_init_imports_on_its_own_under_any_folder_name():
    """pytest imports the repository root's ``__init__.py`` under the checkout folder's name."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("groundmap-main", ROOT / "__init__.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.get_method is groundmap.get_method
