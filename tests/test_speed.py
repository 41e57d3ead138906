"""groundmap speed: the report's keys, its planted-truth judgements and the replayed path's order."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mcap_support import PlantedFloor, texture

import methods
from bench.main import main
from bench.speed import baseline_locate, sample_indices, serpentine_order
from datasets import write_session
from datasets.session import Session

ROW_KEYS = {"method", "crop", "queries", "map_build_s", "first_global_ms", "global_ms", "tracking_ms",
            "baseline_ms", "ratio", "global_correct", "tracking_correct", "baseline_correct", "peak_rss_mb"}
TRACK_KEYS = {"method", "radius_px", "min_confidence", "min_score_ratio", "frames", "located", "tracked",
              "global_searches", "fallbacks", "seconds", "fps", "track_locate_ms", "global_locate_ms",
              "median_error_mm", "poses_with_truth", "stopped_by"}
REPORT_KEYS = {"machine", "survey", "queries", "repeat", "tolerance_mm", "tracking_radius_px", "results", "track",
               "peak_rss_mb", "seconds"}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A planted survey and 8 queries at seeded places inside it, on disk."""
    floor = PlantedFloor(seed=5)
    rng = np.random.default_rng(5)
    centres = [(float(rng.integers(*floor.x_range)) + 0.5, float(rng.integers(*floor.y_range)) + 0.5)
               for _ in range(8)]
    folder = tmp_path_factory.mktemp("speed")
    write_session(floor.survey, folder / "survey.mcap", image_format="png")
    write_session(Session(floor.path(centres), floor.MM_PER_PX, "queries", {}), folder / "queries.mcap",
                  image_format="png")
    return folder


def test_speed_json_prints_the_documented_keys(dataset, capsys):
    status = main(["speed", "--survey", str(dataset / "survey.mcap"), "--methods", methods.DEFAULT_METHOD,
                   "--crops", "60x80", "--repeat", "3", "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert set(report) == REPORT_KEYS
    assert report["queries"] == str(dataset / "queries.mcap") and report["repeat"] == 3
    (row,) = report["results"]
    assert set(row) == ROW_KEYS
    assert (row["method"], row["crop"], row["queries"]) == (methods.DEFAULT_METHOD, "60x80", 3)
    # Planted truth: every answer, the baseline's too, is where the crop was cut.
    assert row["global_correct"] == row["tracking_correct"] == row["baseline_correct"] == 1.0
    assert row["ratio"] == pytest.approx(row["global_ms"] / row["baseline_ms"], rel=1e-3)
    assert set(report["track"]) == TRACK_KEYS
    assert report["track"]["frames"] == report["track"]["located"] == 8
    assert report["track"]["median_error_mm"] < PlantedFloor.MM_PER_PX


def test_speed_text_report_and_refusals(dataset, capsys):
    assert main(["speed", "--survey", str(dataset / "survey.mcap"), "--methods", methods.DEFAULT_METHOD,
                 "--crops", "60x80", "--repeat", "1", "--no-track", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("| method | crop |") and f"| {methods.DEFAULT_METHOD} | 60x80 |" in text
    assert "track (" not in text
    assert main(["speed", "--queries", str(dataset / "queries.mcap")]) == 2
    assert "--queries needs --survey" in capsys.readouterr().err
    assert main(["speed", "--survey", str(dataset / "nowhere" / "survey.mcap"), "--quiet"]) == 2
    assert "no query session" in capsys.readouterr().err
    assert main(["speed", "--survey", str(dataset / "survey.mcap"), "--crops", "60by80", "--quiet"]) == 2
    assert "expected HxW" in capsys.readouterr().err


@pytest.mark.parametrize("size", [(60, 80), (31, 47)])
def test_baseline_finds_a_planted_crop(size):
    gray = texture(np.random.default_rng(1), 200, 260, gray=True)
    h, w = size
    x0, y0 = 123, 57
    x, y = baseline_locate(gray.astype(np.float32), gray[y0:y0 + h, x0:x0 + w])
    assert (x, y) == (x0 + (w - 1) / 2, y0 + (h - 1) / 2)


def test_serpentine_runs_down_one_lane_and_up_the_next():
    floor = PlantedFloor()
    # Survey columns at x = 0 and 0.28 m, the midline at 0.14 m; queries listed out of order.
    poses = np.array([[0.28, 0.10, 0], [0.0, 0.20, 0], [0.14, 0.05, 0], [0.0, 0.05, 0], [0.29, 0.30, 0],
                      [0.13, 0.25, 0], [0.01, 0.12, 0]])
    order = serpentine_order(poses, floor.survey)
    assert order.tolist() == [3, 6, 1, 5, 2, 0, 4]


def test_sample_indices_spread_over_the_queries():
    assert sample_indices(189, 10).tolist() == [0, 21, 42, 63, 84, 104, 125, 146, 167, 188]
    assert sample_indices(3, 10).tolist() == [0, 1, 2]
