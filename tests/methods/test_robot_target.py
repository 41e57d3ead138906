"""A REP 103 robot end to end, from bags the project records itself: its survey builds, its drive tracks.

The robot (datasets/synthetic/_robot_bag.py) publishes base_link odometry at 20 Hz out of step with its
30 Hz camera, the camera 0.12 m ahead of base_link on /tf_static, the odometry 0.6 % off in scale with a
heading walk. Nothing is told to groundmap but the bags.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from groundmap import methods
from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan
from groundmap.datasets._frames import floor_to_base
from groundmap.datasets._mcap_io import load_bag, read_session
from groundmap.datasets._session import Pose, quaternion_to_yaw
from groundmap.datasets.synthetic._drive_sessions import drive_floor
from groundmap.datasets.synthetic._drives import OdometryErrors, random_walk_drive, serpentine_drive
from groundmap.datasets.synthetic._robot_bag import ROBOT_MOUNT, write_robot_bag
from groundmap.datasets.synthetic._robot_motion import Motion

ERRORS = OdometryErrors(scale_error_pct=0.6, heading_walk_deg_per_sqrt_m=0.3)
MOTION = Motion(rate_hz=60.0)        # the simulation's tick; odometry every 3rd, the camera every 2nd


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    folder = tmp_path_factory.mktemp("robot")
    floor, area = drive_floor(plan=SurveyPlan(columns=3, stops=4), seed=5)
    survey = serpentine_drive(area, seed=5, errors=ERRORS, motion=MOTION)
    write_robot_bag(survey, floor, folder / "survey.mcap", seed=5)
    drive = random_walk_drive(area, seed=6, errors=ERRORS, motion=MOTION, length_m=1.0)
    write_robot_bag(drive, floor, folder / "drive.mcap", role="queries", camera_hz=30.0, seed=6, stream=33)
    return folder


def _stamps(bag, topic):
    from groundmap.datasets._message_decoding import decoder_for

    info = bag.topics[topic]
    decode = decoder_for(info.schema_name, info.message_encoding)
    return np.array([decode(m.data).stamp_ns for m in bag.messages if m.topic == topic])


def test_the_robot_records_as_a_ros_2_robot_does(robot):
    bag = load_bag(robot / "drive.mcap")
    assert bag.topics["/odom"].schema_name == "nav_msgs/msg/Odometry"
    odometry, pictures = _stamps(bag, "/odom"), _stamps(bag, "/camera/image/compressed")
    assert np.median(np.diff(odometry)) / 1e6 == pytest.approx(50.0, abs=0.5)       # 20 Hz
    assert np.median(np.diff(pictures)) / 1e6 == pytest.approx(33.3, abs=0.5)       # 30 Hz
    assert len(set(odometry) & set(pictures)) < 0.4 * len(pictures)                 # out of step
    session = read_session(robot / "drive.mcap")
    assert all(f.pose is not None for f in session.frames)                           # interpolated, all


def test_the_survey_builds_and_the_drive_tracks_within_10_mm_with_map_to_odom(robot, capsys):
    survey = read_session(robot / "survey.mcap")
    gmap = methods.get("i20_ratio_global").build_map(survey)
    consistency = gmap.meta["mosaic"]["consistency"]
    assert consistency["accepted"] >= 0.95 * consistency["pairs"] > 0
    gmap.save(robot / "floor.gmap")

    out = robot / "track.mcap"
    assert main(["track", "--map", str(robot / "floor.gmap"), str(robot / "drive.mcap"), "--out", str(out),
                 "--json", "--quiet"]) == 0
    json.loads(capsys.readouterr().out)
    drive = read_session(robot / "drive.mcap")
    truth = {f.stamp_ns: floor_to_base(Pose(*t), ROBOT_MOUNT) for f, t in zip(drive.frames, drive.meta["true_poses"])}
    poses, odom_links = {}, []
    with AnyReader([Path(out)]) as reader:
        for connection, stamp, raw in reader.messages():
            if connection.topic == "/groundmap/pose":
                m = reader.deserialize(raw, connection.msgtype)
                q = m.pose.orientation
                poses[stamp] = (m.pose.position.x, m.pose.position.y, quaternion_to_yaw(q.x, q.y, q.z, q.w))
                assert m.header.frame_id == "map"
            elif connection.topic == "/tf":
                (link,) = reader.deserialize(raw, connection.msgtype).transforms
                odom_links.append((link.header.frame_id, link.child_frame_id))
            elif connection.topic == "/tf_static":
                (mount,) = reader.deserialize(raw, connection.msgtype).transforms
                assert mount.transform.translation.x == pytest.approx(0.12)
    first = min(poses)
    after_first = [s for s in truth if s >= first]
    assert len(poses) >= 0.95 * len(after_first)
    assert set(odom_links) == {("map", "odom")} and len(odom_links) >= 0.95 * len(poses)   # each confident pose
    error_mm, heading_deg = _after_one_rigid_motion(poses, truth)
    assert np.mean(error_mm < 10.0) >= 0.99
    assert np.median(heading_deg) < 1.0


def _after_one_rigid_motion(poses: dict, truth: dict) -> tuple[np.ndarray, np.ndarray]:
    """Position errors (mm) and heading errors (degrees) after the one rotation and shift of the plane
    (no mirror, no scale) that best lays the estimates on the truth."""
    stamps = sorted(poses)
    a = np.array([poses[s][:2] for s in stamps])
    b = np.array([(truth[s].x_m, truth[s].y_m) for s in stamps])
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    rotation = (u @ np.diag([1.0, np.sign(np.linalg.det(u @ vt))]) @ vt).T
    error = np.linalg.norm((a - ca) @ rotation.T + cb - b, axis=1) * 1000.0
    turn = math.atan2(rotation[1, 0], rotation[0, 0])
    heading = np.degrees(np.abs([math.remainder(poses[s][2] + turn - truth[s].yaw, math.tau) for s in stamps]))
    return error, heading
