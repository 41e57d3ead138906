"""Simulated drives: the true motion, the odometry's errors, the camera's firing, the files, the queries."""

import math

import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, UserError, read_session
from groundmap.datasets._mcap_io import load_bag
from groundmap.datasets._session import Pose
from groundmap.datasets.synthetic._camera import Camera
from groundmap.datasets.synthetic._drive_queries import Coverage, free_offmap_poses, free_query_poses
from groundmap.datasets.synthetic._drive_sessions import (
    default_area,
    drive_floor,
    drive_session,
    true_pose_session,
    write_drive,
)
from groundmap.datasets.synthetic._drives import OdometryErrors, integrate_odometry, random_walk_drive, serpentine_drive
from groundmap.datasets.synthetic._geometry import view_corners
from groundmap.datasets.synthetic._tracking_drive import EDGE_WANDER, tracking_drive, view_share_outside

CAMERA = Camera()
AREA = default_area()                          # the thesis grid's footprint, 2.64 × 2.54 m
SMALL = default_area(SurveyPlan(columns=3, stops=4))
EXACT = OdometryErrors(scale_error_pct=0.0, heading_walk_deg_per_sqrt_m=0.0)


def _wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def test_serpentine_drives_lanes_to_and_fro_at_the_asked_overlap():
    drive = serpentine_drive(AREA, overlap=0.5, lane_spacing_mm=200.0, seed=1)
    lanes = drive.meta["lanes"]
    assert len(lanes) == 13 and max(np.diff([lane["y_m"] for lane in lanes])) <= 0.2 + 1e-9
    true = drive.true_poses[drive.frames]
    # every frame lies on a lane, facing along it with a few degrees of wander
    lane_of = np.argmin(np.abs(true[:, 1, None] - np.array([lane["y_m"] for lane in lanes])[None]), axis=1)
    heading = np.array([lanes[k]["heading_deg"] for k in lane_of])
    wander = _wrap_deg(np.degrees(true[:, 2]) - heading)
    assert 0.5 < np.std(wander) < 4.0 and np.abs(wander).max() < 12.0
    assert set(heading) == {0.0, 180.0}
    lateral_mm = np.abs(true[:, 1] - np.array([lanes[k]["y_m"] for k in lane_of])) * 1000
    assert lateral_mm.max() < 40.0
    # along a lane frames come every half view width (rounded to fit the lane), the lane's ends included
    same_lane = lane_of[1:] == lane_of[:-1]
    steps = np.hypot(*np.diff(true[:, :2], axis=0).T)[same_lane]
    assert np.median(steps) == pytest.approx(2.24 / 12, rel=0.05)
    assert steps.max() < 0.2 and steps.min() > 0.05
    # at 0.3 m/s the whole drive takes about as long as its path
    seconds = (drive.stamps_ns[-1] - drive.stamps_ns[0]) / 1e9
    assert 13 * 2.24 / 0.3 < seconds < 13 * 2.24 / 0.3 + 60


def test_exact_odometry_reproduces_the_truth_and_a_scale_error_stretches_distances():
    drive = serpentine_drive(SMALL, seed=0, errors=EXACT)
    np.testing.assert_allclose(drive.odometry, drive.true_poses, atol=1e-9)
    rng = np.random.default_rng(0)
    line = np.column_stack([np.linspace(0, 2, 401), np.zeros(401), np.zeros(401)])
    odometry, twist, scale = integrate_odometry(line, np.zeros(401, bool), OdometryErrors(1.0, 0.0), rng, 0.02)
    assert odometry[-1, 0] == pytest.approx(2.0 * (1 + scale)) and abs(scale) == pytest.approx(0.01)
    assert twist[1:, 0] == pytest.approx(0.005 / 0.02 * (1 + scale))


def test_the_heading_random_walk_grows_with_the_square_root_of_distance():
    line = np.column_stack([np.linspace(0, 4, 201), np.zeros(201), np.zeros(201)])
    errors = OdometryErrors(scale_error_pct=0.0, heading_walk_deg_per_sqrt_m=0.5)
    final = [integrate_odometry(line, np.zeros(201, bool), errors, np.random.default_rng(s), 0.02)[0][-1, 2]
             for s in range(300)]
    assert np.degrees(np.std(final)) == pytest.approx(0.5 * math.sqrt(4.0), rel=0.15)


def test_default_odometry_drifts_centimetres_over_a_serpentine_survey():
    drifts = [serpentine_drive(AREA, seed=s).meta["odometry_drift_mm"] for s in range(3)]
    assert all(20.0 < d < 120.0 for d in drifts)


def test_random_walk_loops_and_takes_frames_at_every_heading():
    drive = random_walk_drive(AREA, length_m=20.0, seed=3)
    true = drive.true_poses[drive.frames]
    assert len(drive.frames) == pytest.approx(20.0 / 0.2, rel=0.1)
    assert np.histogram(np.degrees(true[:, 2]), bins=4, range=(-180, 180))[0].min() > 0
    # it comes back: some pair of frames far apart in time sees the same floor
    far_in_time = np.abs(np.arange(len(true))[:, None] - np.arange(len(true))[None]) > 10
    close = np.hypot(*(true[:, None, :2] - true[None, :, :2]).transpose(2, 0, 1)) < 0.1
    assert (far_in_time & close).any()
    for pose in true:
        corners = view_corners(CAMERA, Pose(*pose))
        assert (corners.min(axis=0) >= np.array(AREA[:2]) - 1e-9).all()
        assert (corners.max(axis=0) <= np.array(AREA[2:]) + 1e-9).all()


def test_tracking_drive_stops_turns_hurries_leaves_the_map_and_is_kidnapped():
    drive = tracking_drive(AREA, duration_s=125.0, seed=5)
    assert (drive.stamps_ns[-1] - drive.stamps_ns[0]) / 1e9 >= 120.0
    assert np.diff(drive.stamps_ns) == pytest.approx(1e9 / 30, abs=1)
    events = {e["kind"]: e for e in drive.meta["events"]}
    true, odo = drive.true_poses[drive.frames], drive.odometry[drive.frames]
    stop = events["stop"]
    still = true[stop["first_frame"]:stop["last_frame"] + 1]
    assert stop["last_frame"] - stop["first_frame"] >= 80 and np.ptp(still, axis=0).max() < 1e-12
    turn = events["turn"]
    turned = np.unwrap(true[turn["first_frame"]:turn["last_frame"] + 1, 2])
    assert abs(turned[-1] - turned[0]) == pytest.approx(2 * math.pi, abs=0.1)
    assert np.ptp(true[turn["first_frame"]:turn["last_frame"] + 1, :2], axis=0).max() < 1e-12
    k = events["kidnap"]["frame"]
    assert len(true) - k >= 125 * 30 / 7 - 1   # a seventh of the drive left after the put-down
    assert math.hypot(*(true[k, :2] - true[k - 1, :2])) >= 1.0
    assert math.hypot(*(odo[k, :2] - odo[k - 1, :2])) < 0.02
    assert (np.diff(drive.stamps_ns[drive.frames])[k - 1]) / 1e9 >= 2.0
    # a fast stretch at 0.5 m/s
    fast = events["fast"]
    moved = np.hypot(*np.diff(true[fast["first_frame"]:fast["last_frame"] + 1, :2], axis=0).T) * 30
    assert np.median(moved) == pytest.approx(0.5, rel=0.05)
    # a run along the edge with about 30 % of the view past it for seconds, then an excursion off the
    # mapped area and back: only their frames have views outside the area
    outside = [not ((c := view_corners(CAMERA, Pose(*p))).min(axis=0) >= AREA[:2]).all()
               or not (c.max(axis=0) <= AREA[2:]).all() for p in true]
    (e0, e1), (first, last) = drive.meta["off_map_frames"]
    assert np.flatnonzero(outside).tolist() == list(range(e0, e1 + 1)) + list(range(first, last + 1))
    edge = events["edge"]
    assert edge["first_frame"] <= e0 <= e1 <= edge["last_frame"] and (e1 - e0 + 1) / 30 >= 3.0
    shares = np.array([view_share_outside(CAMERA, p, AREA) for p in true[e0:e1 + 1]])
    assert 0.3 - 0.03 <= np.median(shares[shares > 0.2]) <= 0.3 + 0.07 and shares.max() <= 0.3 + EDGE_WANDER
    assert edge["max_share"] == pytest.approx(shares.max(), abs=1e-3)
    beyond = drive.meta["beyond_edge_frames"]
    assert all(first <= a <= b <= last for a, b in beyond)   # only the excursion goes further past
    assert events["offmap"]["first_frame"] <= first <= last <= events["offmap"]["last_frame"]
    assert 1.0 <= (last - first + 1) / 30 <= 5.0


def test_a_drive_file_is_a_robots_bag_with_odometry_on_odom(tmp_path):
    floor, area = drive_floor(plan=SurveyPlan(columns=3, stops=4), seed=4)
    assert area == SMALL
    drive = serpentine_drive(SMALL, seed=4)
    path = write_drive(drive, floor, tmp_path / "survey.mcap", seed=4)
    bag = load_bag(path)
    assert bag.topics["/odom"].schema_name == "nav_msgs/msg/Odometry"
    assert bag.topics["/odom"].count == len(drive.stamps_ns)
    session = read_session(path)
    assert len(session) == len(drive.frames) and session.role == "survey"
    np.testing.assert_allclose(session.poses_array(), drive.odometry[drive.frames], atol=1e-12)
    np.testing.assert_allclose(np.array(session.meta["true_poses"]), drive.true_poses[drive.frames])
    assert session.meta["path"] == "serpentine" and session.meta["pose_source"] == "odometry"
    truth = true_pose_session(session)
    np.testing.assert_allclose(truth.poses_array(), drive.true_poses[drive.frames])
    # the pictures are taken at the true pose: the in-memory session renders the same frames
    memory = drive_session(drive, floor, seed=4)
    assert len(memory) == len(session) and memory.frames[0].image.shape == (240, 320, 3)
    with pytest.raises(UserError, match="true_poses"):
        true_pose_session(type(session)(session.frames[:1], 1.25, "survey", {}))


def _inside_some_view(point, views, tol=0.0):
    for corners in views:
        edges = np.roll(corners, -1, axis=0) - corners
        rel = point - corners
        if (edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0] >= -tol).all():
            return True
    return False


def test_queries_at_any_heading_see_only_surveyed_floor_and_offmap_views_none():
    drive = serpentine_drive(AREA, seed=2)
    floor_box = (-0.26, -0.21, 2.96, 2.91)
    poses = [Pose(*p) for p in drive.true_poses[drive.frames]]
    views = [view_corners(CAMERA, p) for p in poses]
    coverage = Coverage(poses, CAMERA, floor_box)
    queries, scales, where = free_query_poses(coverage, seed=2, count=40, lanes=drive.meta["lanes"])
    assert where.count("on-lane") == 20 and where.count("between-lanes") == 20
    headings = np.degrees([q.yaw for q in queries])
    assert headings.min() < -90 and headings.max() > 90
    lanes = np.array([lane["y_m"] for lane in drive.meta["lanes"]])
    for query, scale, kind in zip(queries, scales, where):
        distance = np.abs(query.y_m - lanes).min()
        assert distance <= 0.015 + 1e-9 if kind == "on-lane" else abs(distance - 0.0933) < 0.016
        corners = view_corners(CAMERA, query, scale)
        samples = [a + t * (b - a) for a, b in zip(corners, np.roll(corners, -1, axis=0))
                   for t in np.linspace(0, 1, 9)]
        assert all(_inside_some_view(p, views) for p in samples)
    offmap, off_scales = free_offmap_poses(coverage, seed=2, count=20)
    for query, scale in zip(offmap, off_scales):
        corners = view_corners(CAMERA, query, scale)
        samples = [a + t * (b - a) for a, b in zip(corners, np.roll(corners, -1, axis=0))
                   for t in np.linspace(0, 1, 9)] + [np.array([query.x_m, query.y_m])]
        assert not any(_inside_some_view(p, views, tol=0.003) for p in samples)


def test_record_synthetic_serpentine_writes_survey_queries_and_offmap(tmp_path, capsys):
    out = tmp_path / "drive"
    assert main(["record", "synthetic", "--path", "serpentine", "--columns", "3", "--stops", "4",
                 "--queries", "4", "--offmap", "2", "--seed", "1", "--out", str(out)]) == 0
    survey = read_session(out / "survey.mcap")
    queries = read_session(out / "queries.mcap")
    offmap = read_session(out / "offmap.mcap")
    assert survey.meta["path"] == "serpentine" and len(survey.meta["lanes"]) == 4
    assert len(queries) == 4 and queries.meta["where"] == ["on-lane"] * 2 + ["between-lanes"] * 2
    assert len(offmap) == 2 and offmap.meta["offmap"] is True
    assert (out / "floor.png").stat().st_size > 0
    assert main(["record", "synthetic", "--path", "serpentine", "--overlap", "1", "--out", str(tmp_path / "b")]) == 2
    assert "overlap" in capsys.readouterr().err


def test_the_bench_splits_free_path_queries_on_lane_and_between_lanes():
    from groundmap.bench._truth import query_splits
    from groundmap.datasets import Session

    survey = Session([], 1.25, "survey", {"path": "serpentine", "lanes": [{"y_m": 0.0}, {"y_m": 0.2}]})
    splits = query_splits(survey, np.array([[1.0, 0.01, 0.0], [1.0, 0.11, 2.0], [0.3, 0.19, -1.0]]))
    assert list(splits) == ["within", "between", "within"]
    walk = Session([], 1.25, "survey", {"path": "random-walk"})
    assert list(query_splits(walk, np.zeros((2, 3)))) == ["within", "within"]


def test_a_tracking_drive_is_smeared_by_its_speed_and_shows_no_mapped_floor_off_the_map():
    from groundmap.datasets.synthetic._tracking_render import motion_smear, off_map_views

    floor, area = drive_floor(plan=SurveyPlan(columns=3, stops=4), seed=4)
    drive = tracking_drive(area, duration_s=40.0, seed=2)
    events = {e["kind"]: e for e in drive.meta["events"]}
    stop, fast = events["stop"], events["fast"]
    still = motion_smear(drive, int(drive.frames[(stop["first_frame"] + stop["last_frame"]) // 2]), CAMERA)
    hurried = max(motion_smear(drive, int(t), CAMERA).motion_blur_px
                  for t in drive.frames[fast["first_frame"]:fast["last_frame"] + 1])
    # 0.5 m/s over a 4 ms exposure: 2 mm, 1.6 px
    assert still.motion_blur_px == 0.0 and hurried == pytest.approx(0.5 * 4.0 / 1.25, rel=0.05)
    views = off_map_views(drive, floor, CAMERA)
    assert sorted(views) == [k for first, last in drive.meta["off_map_frames"] for k in range(first, last + 1)]
    for k, (pose, shown) in views.items():   # at its true pose, on the floor extended by its mirror image
        assert pose == Pose(*drive.true_poses[drive.frames[k]])
        x0, y0, x1, y1 = shown.extent_m()
        corners = view_corners(CAMERA, pose)
        assert (corners.min(axis=0) >= (x0, y0)).all() and (corners.max(axis=0) <= (x1, y1)).all()
    col, row = shown.to_pixel(*floor.extent_m()[:2])
    assert np.array_equal(shown.image[int(np.ceil(row)):int(np.ceil(row)) + floor.image.shape[0],
                                      int(np.ceil(col)):int(np.ceil(col)) + floor.image.shape[1]], floor.image)
