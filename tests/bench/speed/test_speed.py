"""groundmap speed: the report's keys, its planted-truth judgements and the replayed path's order."""

from __future__ import annotations

import json
import multiprocessing
import time

import numpy as np
import psutil
import pytest

from groundmap.bench._machine import PeakMemory, cpu_model
from groundmap.bench.speed._crops import TRACKING_RADIUS_PX, baseline_locate, sample_indices
from groundmap.bench.speed._replay import serpentine_order
from groundmap.bench.speed._targets import TARGET_CROP, check_targets
from groundmap.cli._main import main
from groundmap.datasets import write_session
from groundmap.datasets._session import Session
from groundmap.methods.tracking._tracker import Tracker
from support.mcap import PlantedFloor, texture

ROW_KEYS = {"method", "crop", "queries", "map_build_s", "first_global_ms", "global_ms", "tracking_ms",
            "baseline_ms", "ratio", "global_correct", "tracking_correct", "baseline_correct", "exhaustive_agreement",
            "peak_rss_mb", "calibrate_s"}
TRACK_KEYS = {"method", "radius_px", "wide_radius_px", "min_confidence", "min_score_ratio", "frames", "located",
              "tracked", "widened", "global_searches", "fallbacks", "confident", "lost", "seconds", "fps", "track_locate_ms",
              "track_radius_px", "wide_locate_ms", "global_locate_ms", "median_error_mm", "poses_with_truth",
              "stopped_by", "search_workers", "workers_start_s", "one_process", "hypotheses"}
REPORT_KEYS = {"machine", "survey", "queries", "repeat", "tolerance_mm", "tracking_radius_px", "results", "track",
               "peak_rss_mb", "peak_total_mb", "builds", "load_average_end", "seconds", "targets"}
MACHINE_KEYS = {"cpus", "usable_cpus", "cpu_model", "load_average", "platform", "python", "numpy", "scipy", "opencv"}
METHOD = "i20_ratio"   # the thesis's best; fast to build on the planted survey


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
    status = main(["speed", "--survey", str(dataset / "survey.mcap"), "--methods", f"{METHOD},gray17",
                   "--crops", "60x80", "--repeat", "3", "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert set(report) == REPORT_KEYS and set(report["machine"]) == MACHINE_KEYS
    assert report["queries"] == str(dataset / "queries.mcap") and report["repeat"] == 3
    assert report["tracking_radius_px"] == TRACKING_RADIUS_PX == Tracker.radius_for(3)
    row, other = report["results"]
    assert set(row) == set(other) == ROW_KEYS
    assert (row["method"], row["crop"], row["queries"]) == (METHOD, "60x80", 3)
    # Planted truth: every answer, the baseline's too, is where the crop was cut; the first
    # method's answers are its exhaustive search's (the others are not compared).
    assert row["global_correct"] == row["tracking_correct"] == row["baseline_correct"] == 1.0
    assert row["exhaustive_agreement"] == 1.0 and other["exhaustive_agreement"] is None
    assert row["ratio"] == pytest.approx(row["global_ms"] / row["baseline_ms"], rel=1e-3)
    assert set(report["track"]) == TRACK_KEYS
    assert report["track"]["frames"] == report["track"]["located"] == 8
    assert report["track"]["median_error_mm"] < PlantedFloor.MM_PER_PX
    assert "not synthetic" in report["track"]["hypotheses"]["skipped"]   # a planted survey names no floor
    # As `groundmap track --workers N` runs: a whole-map search worker per core (the same answers
    # are checked inside), and as its default does, in one process.
    cores = report["machine"]["usable_cpus"]
    assert report["track"]["search_workers"] == (cores if cores > 1 else 0)
    assert cores == 1 or set(report["track"]["one_process"]) == TRACK_KEYS - {"method", "radius_px", "wide_radius_px",
                                                                "min_confidence", "min_score_ratio",
                                                                "search_workers", "workers_start_s", "one_process",
                                                                "hypotheses"}
    # No 120x160 row: only the targets that do not need it.
    workers = f" (--workers {cores})" if cores > 1 else ""
    assert [t["target"] for t in report["targets"]] == [
        "map build s", f"map build s through groundmap map build ({METHOD})",
        f"map build s through a plain script ({METHOD})", f"groundmap track frames/s{workers}", "peak memory MB"]
    # The first method's build, each way in a fresh process, read back from what that process printed.
    builds = report["builds"]
    assert builds["method"] == METHOD and 0 <= builds["cli_s"] < 60 and 0 < builds["library_s"] < 60   # printed to 0.1 s


def test_speed_text_report_and_refusals(dataset, capsys):
    assert main(["speed", "--survey", str(dataset / "survey.mcap"), "--methods", METHOD,
                 "--crops", "60x80", "--repeat", "1", "--no-track", "--no-builds", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("| method | crop |") and f"| {METHOD} | 60x80 |" in text
    assert "track (" not in text and f"machine: {cpu_model()}, " in text
    assert "targets:\n- map build s: " in text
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


def _report(ratio, tracking_ms, agreement, fps, build_s=2.0, peak=500.0):
    row = {"method": METHOD, "crop": TARGET_CROP, "ratio": ratio, "tracking_ms": tracking_ms,
           "exhaustive_agreement": agreement, "map_build_s": build_s}
    later = {**row, "method": "gray17", "ratio": 9.0}
    return {"results": [row, later], "track": {"fps": fps}, "peak_rss_mb": peak, "peak_total_mb": peak}


def test_targets_are_read_from_the_first_methods_target_row():
    met = check_targets(_report(0.05, 0.8, 1.0, 250.0))
    assert [t["target"] for t in met] == [f"global locate / cv2 ({METHOD}, {TARGET_CROP})",
                                          "global answers = exhaustive search", f"tracking locate ms ({TARGET_CROP})",
                                          "map build s", "groundmap track frames/s", "peak memory MB"]
    assert all(t["met"] for t in met)
    missed = check_targets(_report(0.11, 1.2, 0.9, 150.0, build_s=6.0, peak=3000.0))
    assert not any(t["met"] for t in missed)
    assert missed[0]["measured"] == 0.11          # the first method's row, not gray17's


def _hold_memory(megabytes: int, seconds: float) -> None:
    block = np.ones(megabytes * 2 ** 20 // 8)   # touched: resident
    time.sleep(seconds)
    del block


def test_peak_memory_counts_what_a_worker_process_holds():
    ctx = multiprocessing.get_context("spawn")
    before_mb = psutil.Process().memory_info().rss / 2 ** 20
    with PeakMemory() as memory:
        worker = ctx.Process(target=_hold_memory, args=(300, 1.2))   # listed within MEMORY_LIST_S
        worker.start()
        worker.join()
    assert worker.exitcode == 0
    # the worker's 300 MB on top of what this process holds (a spawned child's own ru_maxrss
    # would have started at this process's size instead)
    assert memory.tree_mb >= before_mb + 250 and memory.total_mb >= memory.tree_mb
