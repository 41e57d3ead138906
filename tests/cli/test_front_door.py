"""A user's own survey through the commands alone: export and record back, a free path, a recovered
survey, a wrong scale. Each is checked against the synthetic floor's known truth."""

from __future__ import annotations

import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, read_session
from groundmap.datasets._mcap_io import load_bag, session_from_bag
from groundmap.datasets._plan import grid_plan
from groundmap.datasets.synthetic import record_dataset
from groundmap.methods._map import GroundMap


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("front-door")
    written = record_dataset(folder / "data", plan=SurveyPlan(columns=4, stops=6), offmap=0, sittings=1,
                             queries=6, image_format="png")
    return folder, written["survey"]


def _build(survey, out, *extra) -> int:
    return main(["map", "build", "--survey", str(survey), "--out", str(out), *extra])


def test_export_then_record_images_gives_the_session_back(tiny, capsys):
    folder, survey = tiny
    assert main(["export", str(survey), "--out", str(folder / "frames")]) == 0
    command = capsys.readouterr().out.split("record them back: ", 1)[1].split()
    assert "--grid" in command and command[command.index("--grid") + 1] == "4x6"
    again = folder / "again.mcap"
    command[command.index("--out") + 1] = str(again)
    assert main(command[1:] + ["--quiet"]) == 0
    original, back = read_session(survey), read_session(again)
    assert (back.role, back.mm_per_px, len(back)) == (original.role, original.mm_per_px, len(original))
    for a, b in zip(original.frames, back.frames):
        np.testing.assert_array_equal(a.image, b.image)
        assert a.stamp_ns == b.stamp_ns
        assert (a.pose.x_m, a.pose.y_m, a.pose.yaw) == pytest.approx((b.pose.x_m, b.pose.y_m, b.pose.yaw))
    assert grid_plan(back) == grid_plan(original)


def test_posed_images_without_a_grid_are_a_free_path_that_builds(tiny, tmp_path, capsys):
    folder, survey = tiny
    assert main(["export", str(survey), "--out", str(tmp_path / "frames")]) == 0
    free = tmp_path / "free.mcap"
    assert main(["record", "images", str(tmp_path / "frames"), "--poses", str(tmp_path / "frames" / "poses.csv"),
                 "--mm-per-px", "1.25", "--out", str(free), "--quiet"]) == 0
    session = read_session(free)
    assert grid_plan(session) is None and session.meta["path"] == "free"
    capsys.readouterr()
    assert main(["doctor", str(free)]) == 0
    assert "a free path (no grid plan)" in capsys.readouterr().out
    assert _build(free, tmp_path / "free.gmap") == 0
    gmap = GroundMap.load(tmp_path / "free.gmap")
    assert np.isfinite(gmap.placements[:, 0]).all()


def test_a_survey_recovered_from_a_cut_file_builds(tiny, tmp_path, capsys):
    _, survey = tiny
    data = survey.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 4 // 5])
    assert main(["recover", str(cut), "--out", str(tmp_path / "fixed.mcap")]) == 0
    fixed = read_session(tmp_path / "fixed.mcap")
    assert 0 < len(fixed) < 24
    assert "plan" not in fixed.meta or len(grid_plan(fixed)) == len(fixed)
    assert _build(tmp_path / "fixed.mcap", tmp_path / "fixed.gmap") == 0


def test_a_wrong_scale_builds_with_a_warning_naming_mm_per_px(tiny, tmp_path, capsys):
    _, survey = tiny
    capsys.readouterr()
    assert _build(survey, tmp_path / "right.gmap") == 0
    assert "--mm-per-px" not in capsys.readouterr().err
    assert _build(survey, tmp_path / "wrong.gmap", "--mm-per-px", "1.375") == 0
    err = capsys.readouterr().err
    [line] = [line for line in err.splitlines() if line.startswith("warning:")]
    assert "a wrong scale; the survey suggests --mm-per-px 1.2" in line
    assert GroundMap.load(tmp_path / "wrong.gmap").meta["mosaic"]["warnings"]


def test_a_pose_less_query_list_and_a_tab_import(tiny, tmp_path):
    """Micro-GPS's ``*.test`` list (bare paths) imports as queries without poses; a tab may follow a path."""
    _, survey = tiny
    assert main(["export", str(survey), "--out", str(tmp_path / "hd")]) == 0
    (tmp_path / "hd" / "query.test").write_text("frame_000001.png\nframe_000002.png\n")
    assert main(["import", "microgps", str(tmp_path / "hd" / "query.test"), "--mm-per-px", "1.25",
                 "--out", str(tmp_path / "q.mcap"), "--quiet"]) == 0
    session, _ = session_from_bag(load_bag(tmp_path / "q.mcap"), require_poses=False)
    assert session.role == "queries" and len(session) == 2 and all(f.pose is None for f in session.frames)
    (tmp_path / "hd" / "db.txt").write_text("frame_000001.png\t1 0 8 0 1 4 0 0 1\n")
    assert main(["import", "hdground", str(tmp_path / "hd" / "db.txt"), "--mm-per-px", "1.25",
                 "--out", str(tmp_path / "d.mcap"), "--quiet"]) == 0
    pose = read_session(tmp_path / "d.mcap").frames[0].pose
    assert (pose.x_m, pose.y_m) == pytest.approx(((8 + 159.5) * 1.25e-3, (4 + 119.5) * 1.25e-3))


def test_bench_set_runs_a_labelled_config_variant(tiny, tmp_path):
    """``bench --set sigma1=1.5``: the rows say the variant, and its map was built with it."""
    import pandas as pd

    folder, survey = tiny
    out = tmp_path / "run"
    assert main(["bench", "--survey", str(survey), "--queries", str(folder / "data" / "queries.mcap"),
                 "--methods", "i20_ratio,log", "--set", "sigma1=1.5", "--crops", "120x160", "--parts", "full",
                 "--out", str(out), "--no-figures", "--workers", "1", "--quiet"]) == 0
    assert set(pd.read_csv(out / "trials.csv")["method"]) == {"i20_ratio[sigma1=1.5]", "log"}
    configs = {GroundMap.load(path).method: GroundMap.load(path).config for path in (out / "maps").glob("*.gmap")}
    assert configs["i20_ratio"]["sigma1"] == 1.5 and "sigma1" not in configs["log"]


def test_map_build_draws_its_bars_with_progress_and_none_with_quiet(tiny, tmp_path, capsys):
    _, survey = tiny
    assert _build(survey, tmp_path / "a.gmap", "--method", "i20_ratio", "--progress") == 0
    assert "features" in capsys.readouterr().err              # the mosaic's own bar, though stderr is a file
    assert _build(survey, tmp_path / "b.gmap", "--method", "i20_ratio", "--quiet") == 0
    assert capsys.readouterr().err == ""
