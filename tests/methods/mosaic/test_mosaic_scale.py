"""The scale check: a survey 10 % off its scale is named, with the scale it suggests; the right scale is not,
also on a floor of repeated prints where most pairs are rightly rejected."""

import dataclasses

import numpy as np
import pytest

from groundmap import methods
from groundmap.datasets._plan import SurveyPlan
from groundmap.datasets.synthetic._camera import Camera
from groundmap.datasets.synthetic._dataset import dataset_floor
from groundmap.datasets.synthetic._drive_sessions import drive_floor, drive_session
from groundmap.datasets.synthetic._drives import serpentine_drive
from groundmap.datasets.synthetic._survey import make_survey
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.mosaic._options import MosaicRun
from groundmap.methods.mosaic._pipeline import mosaic_global
from groundmap.methods.mosaic._scale_check import scale_check, similarity_scale
from groundmap.methods.mosaic._sequential import mosaic_sequential
from support.surveys import MM_PER_PX, grid_survey

WRONG = MM_PER_PX * 1.1           # a --mm-per-px 10 % too large: recorded offsets 10 % too short in pixels


def _suggested(report) -> float:
    [warning] = report["warnings"]
    assert "wrong scale" in warning and "--mm-per-px" in warning and "\n" not in warning
    return report["scale"]["suggested_mm_per_px"]


def test_the_similarity_fit_recovers_a_planted_scale_and_turn_despite_wrong_matches():
    rng = np.random.default_rng(0)
    recorded = rng.uniform(-150, 150, (60, 2))
    turn = np.radians(0.7)
    r = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    measured = 1.08 * recorded @ r.T + rng.normal(0, 0.5, recorded.shape)
    measured[:12] += rng.uniform(-60, 60, (12, 2))        # a fifth matched to a copy of the print
    fit = similarity_scale(measured, recorded)
    assert fit["ratio"] == pytest.approx(1.08, abs=0.002) and fit["turn_deg"] == pytest.approx(0.7, abs=0.05)
    assert fit["links"] <= 50
    check, warning = scale_check(measured, recorded, 1.375, tolerance_pct=4.0)
    assert check["suggested_mm_per_px"] == pytest.approx(1.375 / 1.08, rel=0.003) and "8.0 %" in warning
    assert scale_check(measured[:2], recorded[:2], 1.25, tolerance_pct=4.0)[1].startswith("only 0 of 2")


@pytest.fixture(scope="module")
def grid():
    survey, _ = grid_survey()
    return survey, dataclasses.replace(survey, mm_per_px=WRONG)


def test_a_grid_10_percent_off_is_named_with_the_scale_it_suggests(grid):
    right, wrong = grid
    options = MosaicRun(false_match_rate=0.05, null_samples=40)   # a small survey: a small null
    assert mosaic_global(right, i20_ratio, options=options).report["warnings"] == []
    report = mosaic_global(wrong, i20_ratio, options=options).report
    assert _suggested(report) == pytest.approx(MM_PER_PX, rel=0.02)


def test_the_sequential_mosaic_checks_its_scale_too(grid):
    right, wrong = grid
    assert mosaic_sequential(right, i20_ratio).report["warnings"] == []
    assert _suggested(mosaic_sequential(wrong, i20_ratio).report) == pytest.approx(MM_PER_PX, rel=0.02)
    small = mosaic_sequential(dataclasses.replace(right, mm_per_px=MM_PER_PX / 1.1), i20_ratio).report
    assert _suggested(small) == pytest.approx(MM_PER_PX, rel=0.02) and "closer than" in small["warnings"][0]


def test_a_free_path_10_percent_off_is_named_with_the_scale_it_suggests():
    floor, area = drive_floor(plan=SurveyPlan(columns=3, stops=4), seed=3)
    drive = serpentine_drive(area, seed=3)            # odometry 1 % off in distance, as a robot's
    right = drive_session(drive, floor, seed=3)
    options = MosaicRun(false_match_rate=0.05, null_samples=40)   # (the right scale: test_mosaic_free_path)
    report = mosaic_global(dataclasses.replace(right, mm_per_px=right.mm_per_px * 1.1), i20_ratio,
                           options=options).report
    assert report["path"] == "free"
    assert _suggested(report) == pytest.approx(right.mm_per_px, rel=0.02)


def test_repeated_prints_at_the_right_scale_raise_no_warning():
    plan = SurveyPlan(columns=3, stops=5)
    survey = make_survey(dataset_floor(plan, Camera(), floor="laminate", seed=0), plan, seed=0)
    report = methods.get("i20_ratio_global").mosaic(survey, plan).report
    c = report["consistency"]
    assert c["accepted"] * 2 < c["pairs"]              # most pairs rejected: copies of the print score alike
    assert report["warnings"] == [] and report["scale"]["ratio"] == pytest.approx(1.0, abs=0.02)
