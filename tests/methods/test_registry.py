"""The registry and configs: presets, build-time versus locate-time fields, plugins that fail to load."""

from importlib.metadata import EntryPoint

import numpy as np
import pytest

from groundmap import methods
from groundmap.datasets import UserError
from groundmap.methods import GroundMap, Method
from groundmap.methods import _registry as registry
from groundmap.methods._config import build_values, locate_values, whole_number


class BuildsOnly:
    """A class with a build phase and a config but no locate: not a method."""

    name = "builds_only"
    Config = methods.SchwartzConfig

    def build_map(self, survey, **build):
        return None


def test_a_broken_plugin_is_skipped_with_one_line_naming_its_entry_point(monkeypatch):
    group = registry.ENTRY_POINT_GROUP
    broken = [EntryPoint("missing", "no_such_module_for_groundmap:Method", group),
              EntryPoint("not_a_method", "json:dumps", group),
              EntryPoint("builds_only", f"{__name__}:BuildsOnly", group)]
    monkeypatch.setattr(registry, "entry_points", lambda group: broken)
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    with pytest.warns(registry.PluginWarning) as caught:
        names = methods.names()
    lines = [str(w.message) for w in caught]
    assert len(lines) == 3 and all("\n" not in line for line in lines)
    assert "missing = no_such_module_for_groundmap:Method" in lines[0]
    assert "not_a_method = json:dumps" in lines[1] and "not a groundmap Method" in lines[1]
    assert "builds_only = " in lines[2] and "not a groundmap Method" in lines[2] and "builds_only" not in names
    assert {"i20_ratio", "orb", methods.DEFAULT_METHOD} <= set(names)
    assert methods.get("gray9").name == "gray9"          # the built-ins keep working


class Named(type(methods.get("phase_corr"))):
    """A method class whose own name is not its entry point's."""

    name = "some_other_name"


def test_two_entry_points_of_one_name_are_both_refused_in_one_line(monkeypatch):
    group = registry.ENTRY_POINT_GROUP
    found = [EntryPoint("example_twice", "example_plugin:MeanMosaicNCC", group),
             EntryPoint("example_twice", "gradient_plugin:Gradient", group),
             EntryPoint("example_twice", "gradient_plugin:Gradient", group),   # one installed twice
             EntryPoint("renamed", f"{__name__}:Named", group)]
    monkeypatch.setattr(registry, "entry_points", lambda group: found)
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    with pytest.warns(registry.PluginWarning) as caught:
        names = methods.names()
    lines = [str(w.message) for w in caught]
    assert len(lines) == 2 and "example_twice" not in names and "renamed" not in names
    assert lines[0].count("example_twice = ") == 2 and "share one name" in lines[0]
    assert "renamed = " in lines[1] and "'some_other_name'" in lines[1]


def test_user_error_is_a_value_error():
    assert issubclass(UserError, ValueError)
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        methods.get("nope")


def test_presets_are_a_base_method_with_overrides():
    preset = methods.PRESETS["log_global"]
    method = methods.get("log_global", candidates=8)
    assert type(method) is type(methods.get("log")) and method.name == "log_global"
    assert (method.config.mosaicing.mosaic, method.config.robust, method.config.search.candidates) == ("global", True, 8)
    assert preset.base == "log" and "log_global" in methods.names()
    description, defaults = methods.describe("log_global")
    assert description == preset.description and defaults["mosaic"] == "global"
    with pytest.raises(UserError, match="log_global"):   # messages carry the preset's name
        methods.get("log_global", no_such_field=1)


def test_build_and_locate_fields():
    config = methods.get("i20_ratio_global").config
    build, locate = build_values(config), locate_values(config)
    assert {"mosaic", "robust", "sigma1", "calibrate_shapes"} <= set(build)
    assert {"candidates", "coarse_levels", "false_location_rate", "yaw_search", "turn_degrees"} <= set(locate)
    assert not set(build) & set(locate) and len(build) + len(locate) == len(methods.get("i20_ratio").config_dict())
    assert "coarse_levels" in locate_values(methods.get("log").config)     # redefined in LogConfig, still tagged
    same = methods.get("i20_ratio_global", candidates=8, yaw_search="grid")
    other = methods.get("i20_ratio_global", sigma2=3.0)
    base = methods.get("i20_ratio_global").map_identity()
    assert same.map_identity() == base != other.map_identity()


def _map_of(method) -> GroundMap:
    rng = np.random.default_rng(0)
    return GroundMap(features=rng.random((200, 200), dtype=np.float32), gray=np.zeros((200, 200), np.uint8),
                     placements=np.array([[100.0, 100.0, 0.0]]), frame_poses=np.zeros((1, 3)),
                     frame_size=(120, 160), mm_per_px=1.25, method=method.name, config=method.config_dict())


def test_from_map_gives_the_method_with_the_config_that_built_it(tmp_path):
    built_with = methods.get("i20_ratio_global", candidates=6, sigma2=3.0)
    _map_of(built_with).save(tmp_path / "m.gmap")
    method, gmap = Method.from_map(tmp_path / "m.gmap")
    assert method.name == "i20_ratio_global" and method.config == built_with.config
    assert gmap.shape == (200, 200)


def test_a_map_refuses_a_method_with_other_build_fields():
    gmap = _map_of(methods.get("gray17", norm_std=30.0))
    methods.get("gray17", norm_std=30.0, candidates=9).check_map(gmap)        # a locate variant: fine
    with pytest.raises(UserError, match="norm_std=30.0.*build-time"):
        methods.get("gray17").check_map(gmap)


@pytest.mark.parametrize("value", [True, 2.0, "3", -1, 11])
def test_whole_number_refuses_what_is_not_one_in_range(value):
    with pytest.raises(UserError, match=f"levels={value!r}: need a whole number in 0..10"):
        whole_number("levels", value, 0, 10)
    assert whole_number("levels", np.int64(3), 0, 10) == 3


class _Map:
    """A map held whole or in tiles (all the capabilities read of it)."""

    def __init__(self, tiled: bool):
        self.tiled = tiled

    def is_tiled(self) -> bool:
        return self.tiled


@pytest.mark.parametrize("name, phase, heading", [("i20_ratio_global", True, True), ("i20_ratio", True, False),
                                                  ("gray9", False, False), ("orb", False, False)])
def test_a_method_answers_the_trackers_fast_paths_itself(name, phase, heading):
    method = methods.get(name)
    assert method.phase_window_search(_Map(False)) is phase
    assert method.any_heading_search(_Map(False)) is heading
    assert not method.phase_window_search(_Map(True)) and not method.any_heading_search(_Map(True))
