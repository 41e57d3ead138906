"""Options nested by concern: written flat, each name finds its group; a method refuses an option it
does not read; groups are build- or locate-time; map files saved with the flat options of old still load."""

from __future__ import annotations

import numpy as np
import pytest

from groundmap import methods
from groundmap.cli._main import main
from groundmap.errors import UserError
from groundmap.methods import Method
from groundmap.methods._config import build_values, flat_fields, locate_values
from groundmap.methods._options import RobustOptions, SearchOptions
from groundmap.methods.plugins._schwartz_config import SchwartzConfig
from support.surveys import make_survey


def test_a_flat_option_finds_its_group_and_a_whole_group_may_be_given():
    method = methods.get("i20_ratio", coarse_levels=1, turn_degrees=[-1, 0, 1], false_location_rate=0.02)
    c = method.config
    assert c.search == SearchOptions(coarse_levels=1, candidates=4)
    assert c.refine.turn_degrees == (-1.0, 0.0, 1.0) and c.rule.false_location_rate == 0.02
    assert method.config_dict()["coarse_levels"] == 1 and "search" not in method.config_dict()
    assert methods.get("i20_ratio", search=SearchOptions(candidates=9)).config.search.candidates == 9
    assert methods.get("i20_ratio_global").config.refine == RobustOptions(yaw_search="phase", any_heading=True)


@pytest.mark.parametrize("name, option", [("phase_corr", "robust"), ("phase_corr", "any_heading"),
                                          ("orb", "coarse_levels"), ("gray17", "sigma1"), ("log", "colour")])
def test_an_option_the_method_does_not_read_is_refused_in_one_line_naming_both(name, option):
    with pytest.raises(UserError) as refused:
        methods.get(name, **{option: True})
    message = str(refused.value)
    assert f"{name!r}" in message and f"{option!r}" in message and "\n" not in message


def test_phase_corr_takes_only_the_mosaic_and_the_search():
    assert set(flat_fields(methods.get("phase_corr").Config)) == {
        "mosaic", "stop_search_px", "column_search_px", "min_overlap", "coarse_levels", "candidates"}
    assert methods.get("phase_corr").config.search == SearchOptions(coarse_levels=1, candidates=8)


def test_each_group_is_build_or_locate_time_as_the_flat_fields_were():
    config = SchwartzConfig()
    assert set(build_values(config)) == {"mosaic", "stop_search_px", "column_search_px", "min_overlap", "robust",
                                         "located_rule", "calibrate_shapes", "null_frame_step"}
    assert set(locate_values(config)) == {"coarse_levels", "candidates", "turn_degrees", "scales", "refine_radius_px",
                                          "fallback_degrees", "yaw_search", "any_heading", "false_location_rate",
                                          "null_queries", "null_confidence", "global_search"}
    assert len(flat_fields(SchwartzConfig)) == 20   # every option once, whatever its group


def test_a_map_saved_with_the_old_flat_options_still_loads_and_locates(tmp_path):
    survey = make_survey(columns=2, stops=3, seed=5)
    method = methods.get("phase_corr")
    gmap = method.build_map(survey.session)
    # before options were grouped, phase_corr's config carried every Schwartz option, unread
    gmap.config = {**gmap.config, "robust": False, "located_rule": "null", "any_heading": False,
                   "calibrate_shapes": [[60, 120]], "null_frame_step": 1, "false_location_rate": 0.01}
    gmap.save(tmp_path / "old.gmap")
    loaded_method, loaded = Method.from_map(tmp_path / "old.gmap")
    assert loaded.config == method.config_dict()
    query = survey.crop(120, 80, 100, 140)
    found, expected = loaded_method.locate(loaded, query), method.locate(gmap, query)
    assert found.located and (found.x_px, found.y_px) == (expected.x_px, expected.y_px)
    assert np.isfinite(found.score)


def test_the_command_refuses_an_option_the_method_does_not_read_with_status_2(tmp_path, capfd):
    status = main(["map", "build", "--method", "phase_corr", "--survey", str(tmp_path / "none.mcap"),
                   "--set", "robust=true", "--out", str(tmp_path / "m.gmap")])
    err = capfd.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1 and "'robust'" in err and "'phase_corr'" in err
