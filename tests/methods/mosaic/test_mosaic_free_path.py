"""The global mosaic of a free path: frames at 0° and 180°, odometry poses, placed within a pixel of the truth."""

import numpy as np
import pytest

from groundmap import methods
from groundmap.datasets import SurveyPlan, UserError
from groundmap.datasets._plan import grid_plan
from groundmap.datasets.synthetic._camera import Camera
from groundmap.datasets.synthetic._drive_sessions import drive_floor, drive_session
from groundmap.datasets.synthetic._drives import OdometryErrors, serpentine_drive
from groundmap.methods.mosaic._free_path import footprint, free_pairs, turned_canvas
from groundmap.methods.mosaic._report import rigid_placement_error

PLAN = SurveyPlan(columns=4, stops=5)
# a robot whose odometry is off by 2 % and walks 0.5°/√m: centimetres on this small drive
DRIFTING = OdometryErrors(scale_error_pct=2.0, heading_walk_deg_per_sqrt_m=0.5)


@pytest.fixture(scope="module")
def serpentine():
    floor, area = drive_floor(plan=PLAN, seed=3)
    drive = serpentine_drive(area, seed=3, errors=DRIFTING)
    return drive_session(drive, floor, seed=3), drive


def test_a_serpentine_is_a_free_path_and_a_grid_is_not(serpentine):
    session, _ = serpentine
    assert grid_plan(session) is None
    from groundmap.datasets.synthetic._dataset import dataset_floor
    from groundmap.datasets.synthetic._survey import make_survey

    small = SurveyPlan(columns=2, stops=3)
    grid = make_survey(dataset_floor(small, Camera(), seed=1), small, seed=1)
    assert grid_plan(grid) == small
    grid.meta.pop("plan")
    assert grid_plan(grid) == small       # inferred from the poses


def test_free_path_mosaic_places_frames_within_a_pixel_of_the_truth(serpentine):
    session, drive = serpentine
    drift = drive.drift_mm().max()
    assert drift > 15.0                   # the odometry alone is tens of pixels off
    result = methods.get("i20_ratio_global").mosaic(session, None)
    report = result.report
    c = report["consistency"]
    assert report["path"] == "free" and report["pair_kinds"]["loop"] > len(session)
    assert c["accepted"] >= 0.9 * c["pairs"] and c["rms_residual_px"] < 0.5
    assert c["vs_true_poses_rigid"]["rms_px"] < 1.0
    assert c["vs_survey_poses"]["max_px"] > 5.0
    # odometry 2 % off in distance is a robot's, not a wrong scale
    assert report["warnings"] == [] and report["scale"]["ratio"] == pytest.approx(1.0, abs=0.03)
    # the frames keep their heading: lanes at 0° and 180°, corrected by tenths of a degree
    true_yaw = np.array(session.meta["true_poses"])[:, 2]
    turn = np.radians(c["vs_true_poses_rigid"]["turn_deg"])
    error = np.angle(np.exp(1j * (result.placements[:, 2] - true_yaw + turn)))
    assert np.degrees(np.abs(error - np.mean(error))).max() < 0.5


def test_sequential_mosaic_refuses_a_free_path_naming_the_methods_that_map_it(serpentine):
    session, _ = serpentine
    with pytest.raises(UserError, match=r"free path.*i20_ratio_global.*mosaic=global") as err:
        methods.get("i20_ratio").build_map(session)
    assert "\n" not in str(err.value)


def test_turned_canvas_shows_the_frame_in_floor_axes():
    rng = np.random.default_rng(0)
    gray = rng.random((24, 32)).astype(np.float32)
    canvas, inside = turned_canvas(gray, np.pi, 44)
    # turned by 180°: the frame's top-left pixel is at the canvas's bottom-right of the frame's box
    c = (44 - 1) / 2
    assert canvas[int(c + 11.5), int(c + 15.5)] == pytest.approx(gray[0, 0], abs=1e-5)
    assert inside.sum() == 24 * 32 and not inside[0, 0]


def test_pairs_follow_turned_footprints_and_searches_grow_along_the_path():
    centres = np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0], [200.0, 150.0], [100.0, 150.0], [0.0, 150.0]])
    yaws = np.array([0, 0, 0, np.pi, np.pi, np.pi])
    pairs = free_pairs(centres, yaws, (240, 320), min_pair_overlap=0.1, base_search_px=10, drift=0.02,
                       max_search_px=1000)
    by = {(p.a, p.b): p for p in pairs}
    assert by[(0, 1)].kind == "path" and by[(0, 5)].kind == "loop"
    # 0 and 5 are 150 px apart but 550 px apart along the path
    assert by[(0, 5)].search_px == 10 + 11 and by[(0, 1)].search_px == 12
    assert np.allclose(footprint(np.zeros(2), np.pi / 2, (240, 320))[0], (120, -160))


def test_rigid_error_ignores_a_common_turn():
    rng = np.random.default_rng(1)
    truth = rng.random((20, 2)) * 1000
    turn = np.radians(0.5)
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    placed = truth @ rotation.T + (5, -3)
    error = rigid_placement_error(placed, truth, 1.25)
    assert error["rms_px"] < 1e-9 and abs(error["turn_deg"]) == pytest.approx(0.5, abs=1e-6)
