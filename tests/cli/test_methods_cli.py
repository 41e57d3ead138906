"""``groundmap methods``, ``map build`` and ``locate`` end to end, on a tiny survey in an MCAP file."""

import json

import cv2
import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import write_session
from groundmap.errors import UserError
from support.surveys import make_survey


@pytest.fixture(scope="module")
def survey():
    return make_survey(columns=2, stops=4, error_px=3, seed=5)


@pytest.fixture(scope="module")
def survey_file(survey, tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "survey.mcap"
    write_session(survey.session, path, image_format="png")
    return path


@pytest.fixture(scope="module")
def built_map(survey_file):
    out = survey_file.parent / "floor.gmap"
    # The thesis's best map type: the default global variant needs a survey large enough
    # to calibrate its pair threshold, which this tiny one is not.
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(survey_file), "--out", str(out)]) == 0
    return out


def test_methods_json_lists_every_method_with_config_defaults(capsys):
    assert main(["methods", "--json"]) == 0
    listing = json.loads(capsys.readouterr().out)
    assert listing["default"] == "i20_ratio_global"
    by_name = {m["name"]: m for m in listing["methods"]}
    assert {"gray9", "gray17", "log", "i20_angle", "i20_ratio", "phase_corr", "orb",
            "i20_ratio_global", "log_global", "gray17_global"} <= set(by_name)
    assert by_name["log"]["config"]["log_sigma"] == 0.25 and by_name["log"]["config"]["log_size"] == 5
    assert by_name["orb"]["config"]["ratio"] == 0.8
    assert all(m["description"] for m in listing["methods"])


def test_methods_text_marks_the_default(capsys):
    assert main(["methods"]) == 0
    out = capsys.readouterr().out
    assert "i20_ratio_global  (default)" in out and "config: " in out
    assert "preset: i20_ratio with mosaic='global', robust=True, yaw_search='phase'" in out


def test_map_build_writes_map_and_preview(built_map, capsys):
    assert built_map.is_file() and built_map.with_suffix(".png").is_file()
    preview = cv2.imread(str(built_map.with_suffix(".png")))
    assert preview is not None and preview.shape[1] > preview.shape[0]   # gray | features


def test_locate_finds_crops_at_their_floor_position(survey, built_map, tmp_path, capsys):
    places = [(30, 40, 120, 160), (250, 200, 200, 300)]
    paths = []
    for k, (x, y, h, w) in enumerate(places):
        paths.append(tmp_path / f"q{k}.png")
        cv2.imwrite(str(paths[-1]), survey.crop(x, y, h, w))
    capsys.readouterr()
    assert main(["locate", "--map", str(built_map), *map(str, paths), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["method"] == "i20_ratio" and len(report["results"]) == 2
    for (x, y, h, w), r in zip(places, report["results"]):
        assert r["located"] and r["verdict"] == "located" and r["reason"] and 0 <= r["confidence"] <= 1
        truth_m = survey.floor_of(x + (w - 1) / 2, y + (h - 1) / 2)
        # Survey poses are nominal and frames a few px off, so the floor fit is good to a few mm.
        # x_m, y_m are in frame map (z up): the image floor's (x, -y)
        assert np.hypot(r["x_m"] - truth_m[0], r["y_m"] + truth_m[1]) < 0.008
    assert main(["locate", "--map", str(built_map), str(paths[0])]) == 0
    assert "located=yes" in capsys.readouterr().out
    # --near in metres of frame map finds the crop in a window; far from it, not
    first = report["results"][0]
    near = ["locate", "--map", str(built_map), str(paths[0]), "--json", "--radius-m", "0.03", "--near"]
    assert main([*near, str(first["x_m"] + 0.01), str(first["y_m"] - 0.01)]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["located"]
    assert main([*near[:-1], "--near-px", str(first["x_px"] + 6), str(first["y_px"] + 6)]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["located"]
    # The k best distinct places, the answer first, in the JSON too.
    assert main(["locate", "--map", str(built_map), str(paths[0]), "--candidates", "3", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)["results"][0]
    places = [(c["x_px"], c["y_px"]) for c in result["candidates"]]
    assert len(places) == 3 and places[0] == (result["x_px"], result["y_px"])
    assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) > 8 for i, a in enumerate(places) for b in places[i + 1:])
    assert result["candidates"][0]["score"] >= max(c["score"] for c in result["candidates"][1:])


def test_locate_says_why_also_when_not_located(survey_file, tmp_path, capsys):
    """Unrelated texture: the text names the verdict, its reason and the best place all the same."""
    built_map = tmp_path / "default.gmap"   # the default method (this survey is too small for its global mosaic)
    assert main(["map", "build", "--survey", str(survey_file), "--set", "mosaic=sequential", "--out",
                 str(built_map)]) == 0
    rng = np.random.default_rng(3)
    query = tmp_path / "other.png"
    cv2.imwrite(str(query), np.clip(128 + 40 * cv2.GaussianBlur(rng.standard_normal((120, 160)), (0, 0), 2),
                                    0, 255).astype(np.uint8))
    capsys.readouterr()
    assert main(["locate", "--map", str(built_map), str(query), "--candidates", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "best place x_px=" in lines[0] and "located=no" in lines[0] and "(" in lines[0]
    assert lines[0].split(": ", 1)[1].startswith(("not found (", "ambiguous ("))
    assert [l.strip().split(":")[0] for l in lines[1:]] == ["candidate 1", "candidate 2"]
    assert main(["locate", "--map", str(built_map), str(query), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)["results"][0]
    assert result["verdict"] in ("not_found", "ambiguous") and result["reason"] and 0 <= result["chance"] <= 1


def test_locate_takes_locate_time_settings_and_refuses_build_time_ones(survey, built_map, tmp_path, capsys):
    query = tmp_path / "q.png"
    cv2.imwrite(str(query), survey.crop(30, 40, 120, 160))
    capsys.readouterr()
    assert main(["locate", "--map", str(built_map), "--set", "candidates=1", "--set", "coarse_levels=0",
                 str(query), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["results"][0]["located"]
    assert main(["locate", "--map", str(built_map), "--set", "sigma2=3.0", str(query)]) == 2
    assert "build-time option" in capsys.readouterr().err


def test_map_build_with_settings(survey_file, tmp_path, capsys):
    out = tmp_path / "gray.gmap"
    assert main(["map", "build", "--method", "gray9", "--survey", str(survey_file),
                 "--set", "stop_search_px=12", "--set", "norm_std=40", "--out", str(out)]) == 0
    assert "built gray9 map" in capsys.readouterr().out
    from groundmap.methods import GroundMap
    gmap = GroundMap.load(out)
    assert gmap.config["stop_search_px"] == 12 and gmap.config["norm_std"] == 40.0


def test_settings_of_list_fields_are_json_lists():
    from groundmap.cli._map import parse_settings

    assert parse_settings("i20_ratio_global", ["calibrate_shapes=[]", "fallback_degrees=[-4, 4.5]"]) == \
        {"calibrate_shapes": [], "fallback_degrees": [-4, 4.5]}
    for bad in ("fallback_degrees=4", "calibrate_shapes=[[120, 160]"):
        with pytest.raises(UserError, match=r"--set .*the default is"):
            parse_settings("i20_ratio_global", [bad])


@pytest.mark.parametrize("argv, message", [
    (["map", "build", "--method", "sift"], "unknown method 'sift'"),
    (["map", "build", "--method", "i20_ratio_global", "--set", "scales=1.02"], "expected a JSON list"),
    (["map", "build", "--set", "colour=red"], "no config field 'colour'"),
    (["map", "build", "--set", "stop_search_px=wide"], "stop_search_px=wide"),
    (["map", "build", "--set", "mosaic=spiral"], "mosaic"),
    (["map", "build", "--mm-per-px", "-1"], "--mm-per-px"),
])
def test_map_build_mistakes_are_one_line_errors(survey_file, tmp_path, capsys, argv, message):
    argv = argv[:2] + ["--survey", str(survey_file), "--out", str(tmp_path / "x.gmap")] + argv[2:]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x.gmap").exists()


def test_missing_and_corrupt_files_are_one_line_errors(built_map, tmp_path, capsys):
    assert main(["map", "build", "--survey", str(tmp_path / "none.mcap"), "--out", str(tmp_path / "m")]) == 2
    assert main(["locate", "--map", str(built_map), str(tmp_path / "none.png")]) == 2
    (tmp_path / "bad.gmap").write_bytes(b"not a map")
    (tmp_path / "q.png").write_bytes(b"not a png")
    assert main(["locate", "--map", str(tmp_path / "bad.gmap"), str(tmp_path / "q.png")]) == 2
    assert main(["locate", "--map", str(built_map), str(tmp_path / "q.png")]) == 2
    assert main(["locate", "--map", str(built_map), "--near", "1", "2", str(tmp_path / "q.png")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 5 and all(line.startswith("groundmap: error:") for line in lines)


def test_map_build_prints_the_located_thresholds(survey_file, tmp_path, capsys):
    """A robust map's thresholds, with their sample counts, are what a user checks first."""
    out = tmp_path / "robust.gmap"
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(survey_file), "--set", "robust=true",
                 "--set", "located_rule=threshold", "--set", "null_queries=20", "--set", "false_location_rate=0.2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    from groundmap.methods import GroundMap
    saved = GroundMap.load(out).meta["located_thresholds"]
    line = next(l for l in printed.splitlines() if l.startswith("located thresholds at 20% false locations"))
    assert saved and all(f"{size} {t['threshold']:.4f} (20 null samples)" in line for size, t in saved.items())


def test_map_build_of_the_default_says_how_located_is_decided(survey_file, tmp_path, capsys):
    """The default's located needs nothing calibrated: the build says so and saves no thresholds."""
    out = tmp_path / "default.gmap"
    # (this survey is too small for the global mosaic's pair threshold)
    assert main(["map", "build", "--survey", str(survey_file), "--set", "mosaic=sequential", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    from groundmap.methods import GroundMap
    assert "located_thresholds" not in GroundMap.load(out).meta
    assert "located: the best peak of every search must stand out from the same search with the query " \
           "turned by 180° (1% false locations); nothing to calibrate" in printed
