"""Map-relative truth with planted mosaic drift, survey true poses, and the within/between split."""

import json
import math

import numpy as np
import pytest

from groundmap.bench._truth import (
    map_relative_truth,
    map_relative_yaw,
    query_splits,
    rotate,
    split_of,
    survey_true_poses,
)
from groundmap.datasets import Frame, Pose, Session, SurveyPlan, UserError

MM = 1.25
S = MM / 1000
FRAME = (240, 320)


def grid(columns=3, stops=3, col_px=280 / MM, stop_px=140 / MM):
    """Survey poses (m) of a grid and their undistorted placements (map px = floor px)."""
    xy = np.array([(c * col_px, k * stop_px) for c in range(columns) for k in range(stops)])
    poses = np.column_stack([xy * S, np.zeros(len(xy))])
    return poses, np.column_stack([xy, np.zeros(len(xy))])


def test_rigidly_moved_mosaic_carries_truth_exactly():
    poses, places = grid()
    angle, shift = 0.03, np.array([17.0, -9.0])
    moved = np.column_stack([rotate(places[:, :2], angle) + shift, np.full(len(places), angle)])
    points = np.array([[0.05, 0.02], [0.3, 0.21], [0.44, 0.13], [-0.4, -0.3]])   # last one seen by no frame
    expected = rotate(points / S, angle) + shift
    np.testing.assert_allclose(map_relative_truth(points, poses, moved, FRAME, MM), expected, atol=1e-9)


def test_drifted_frame_carries_the_points_only_it_saw():
    poses, places = grid()
    drifted = places.copy()
    drifted[8, :2] += (6.0, -4.0)          # last frame (column 2, stop 2) drifted in the mosaic
    corner = poses[8, :2] + np.array([150, 110]) * S   # inside frame 8 only
    got = map_relative_truth(corner[None], poses, drifted, FRAME, MM)[0]
    np.testing.assert_allclose(got, corner / S + (6.0, -4.0), atol=1e-9)
    # A point frame 8 shares with frame 7 lands between the two frames' answers.
    shared = poses[8, :2] + np.array([0, -100]) * S
    got = map_relative_truth(shared[None], poses, drifted, FRAME, MM)[0]
    alone = shared / S
    assert alone[0] < got[0] < alone[0] + 6 and alone[1] - 4 < got[1] < alone[1]


def test_map_yaw_relative_to_pose_yaw_rotates_the_offset():
    poses = np.array([[0.0, 0.0, 0.2]])
    places = np.array([[500.0, 400.0, 0.2 + 0.1]])     # map shows the frame turned by a further 0.1 rad
    point = np.array([[30 * S, 0.0]])
    got = map_relative_truth(point, poses, places, FRAME, MM)[0]
    np.testing.assert_allclose(got, [500 + 30 * math.cos(0.1), 400 + 30 * math.sin(0.1)], atol=1e-9)


def test_a_query_s_heading_in_the_map_is_turned_by_the_frames_that_saw_it():
    poses, places = grid()
    turned = places.copy()
    turned[:, 2] = 0.03                          # the whole mosaic turned 0.03 rad
    turned[8, 2] = 0.03 + 0.02                   # frame 8 a further 0.02 rad
    poses[8, 2] = 0.01                           # ... while it really stood turned 0.01 rad
    alone = poses[8, :2] + np.array([150, 110]) * S      # inside frame 8 only
    middle = poses[4, :2]          # frame 4 and its neighbours, none turned apart; past pi it wraps
    got = map_relative_yaw(np.array([alone, middle, [np.nan, np.nan]]), np.array([0.5, 3.13, 0.1]),
                           poses, turned, FRAME, MM)
    np.testing.assert_allclose(got[:2], [0.5 + 0.03 + 0.01, 3.13 + 0.03 - 2 * math.pi], atol=1e-9)
    assert np.isnan(got[2])


def test_frames_left_out_of_the_mosaic_are_ignored_and_nan_points_stay_nan():
    poses, places = grid(columns=1, stops=2)
    places[1] = np.nan
    places[0, :2] += 3.0
    got = map_relative_truth(np.array([[0.0, 0.112], [np.nan, np.nan]]), poses, places, FRAME, MM)
    np.testing.assert_allclose(got[0], np.array([0.0, 0.112]) / S + 3.0, atol=1e-9)
    assert np.isnan(got[1]).all()
    with pytest.raises(UserError, match="no survey frame"):
        map_relative_truth(np.zeros((1, 2)), poses, np.full_like(places, np.nan), FRAME, MM)


def _survey(meta=None, n=4):
    frames = [Frame(i, i, np.zeros((4, 4), np.uint8), Pose(0.01 * i, 0.0)) for i in range(n)]
    return Session(frames, MM, "survey", meta or {})


def test_survey_true_poses_prefers_metadata_and_falls_back_to_recorded():
    true = [[0.001 * i, 0.002, 0.0] for i in range(4)]
    for meta in ({"true_poses": true}, {"true_poses": json.dumps(true)}):
        poses, source = survey_true_poses(_survey(meta))
        assert source == "true_poses"
        np.testing.assert_allclose(poses, true)
    poses, source = survey_true_poses(_survey())
    assert source == "recorded" and poses[3, 0] == pytest.approx(0.03)
    with pytest.raises(UserError, match="expected 4 rows"):
        survey_true_poses(_survey({"true_poses": true[:3]}))


def test_split_is_nearer_midline_than_column_centre():
    centres = [0.0, 0.28, 0.56]
    x = np.array([0.0, 0.06, 0.08, 0.14, 0.20, 0.215, 0.28, 0.62, -0.1, 0.9])
    assert list(split_of(x, centres)) == ["within", "within", "between", "between", "between", "within",
                                          "within", "within", "within", "within"]
    assert list(split_of(np.array([0.14, 5.0]), [0.0])) == ["within", "within"]


def test_query_splits_use_the_survey_plan():
    plan = SurveyPlan(columns=3, stops=2, column_step_mm=280, stop_step_mm=140, origin_x_m=1.0)
    survey = _survey({"plan": plan.to_dict()}, n=6)
    queries = np.array([[1.0, 0.3, 0.0], [1.14, 0.1, 0.0], [1.5, 0.0, 0.0], [1.42, 0.2, 1.0]])
    assert list(query_splits(survey, queries)) == ["within", "between", "within", "between"]
