"""A robot's frames (REP 103 / 105): a planted robot motion read back in every output, by hand-worked values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundmap.datasets._frames import (
    FACING_FORWARD,
    Mount,
    base_covariance,
    base_to_floor,
    camera_rotation,
    camera_to_floor,
    floor_to_base,
    floor_to_map,
    grid_placement,
    map_to_odom,
    parse_mount,
    quaternion_matrix,
    se2_times,
)
from groundmap.datasets._mcap_io import read_session
from groundmap.datasets._session import Pose
from groundmap.datasets._session_poses import PoseTrack, interpolate
from groundmap.errors import UserError
from support.mcap import T0, cdr, jpeg, ros_compressed_image, texture, write_bag

AHEAD = Mount((0.12, 0.0, 0.30))          # 0.12 m ahead of base_link, 0.3 m up, image top forward


def test_a_camera_ahead_of_a_robot_facing_north_lands_north_of_it_in_the_mirrored_image_floor():
    # base_link at (1, 2) facing +y (90°): the camera is 0.12 m further along +y, its image top faces +y.
    camera = base_to_floor(Pose(1.0, 2.0, math.pi / 2), AHEAD)
    # image floor = map's (x, -y); the image's column axis (right) = the robot's right = map +x: yaw 0
    assert (camera.x_m, camera.y_m, camera.yaw) == pytest.approx((1.0, -2.12, 0.0), abs=1e-12)
    # and back: base_link's pose in map, then the camera's heading and quaternion
    assert tuple(vars(floor_to_base(camera, AHEAD)).values()) == pytest.approx((1.0, 2.0, math.pi / 2), abs=1e-12)
    assert floor_to_map(camera).yaw == pytest.approx(math.pi / 2)
    r = quaternion_matrix(camera_rotation(math.pi / 2))
    assert r[:, 2] == pytest.approx([0, 0, -1], abs=1e-12)   # optical z: into the floor
    assert -r[:, 1] == pytest.approx([0, 1, 0], abs=1e-12)   # the image's top: the heading
    assert r[:, 0] == pytest.approx([1, 0, 0], abs=1e-12)    # the image's right: the robot's right


def test_the_ros_quaternion_of_a_forward_facing_downward_camera_is_the_mount_default():
    r = quaternion_matrix(FACING_FORWARD)
    assert r[:, 2] == pytest.approx([0, 0, -1], abs=1e-12) and -r[:, 1] == pytest.approx([1, 0, 0], abs=1e-12)
    assert Mount().top_yaw() == pytest.approx(0.0)
    # a camera pose given directly in its optical frame reads the same as base_link's through the mount
    t = (0.3, -0.4, 0.3)
    assert camera_to_floor(t, camera_rotation(0.7)) == pytest.approx(base_to_floor(Pose(0.3, -0.4, 0.7), Mount()))


def test_map_to_odom_is_where_odometry_started_on_the_map():
    odom_in_map = Pose(2.0, -1.0, 0.5)
    base_in_odom = Pose(0.7, 0.2, -0.3)
    base_in_map = se2_times(odom_in_map, base_in_odom)
    assert tuple(vars(map_to_odom(base_in_map, base_in_odom)).values()) == pytest.approx((2.0, -1.0, 0.5))


def test_the_grid_puts_the_map_image_top_row_last_and_at_the_mirrored_place():
    s = 0.002
    m = np.array([[s, 0.0, 1.0], [0.0, s, 3.0]])     # pixel (u, v) -> image floor (1 + s u, 3 + s v)
    resolution, origin = grid_placement(m, height=100)
    assert resolution == pytest.approx(s) and origin.yaw == pytest.approx(0.0)
    # cell (0, 0)'s corner: pixel (-0.5, 99.5) -> image floor (0.999, 3.199) -> map (0.999, -3.199)
    assert (origin.x_m, origin.y_m) == pytest.approx((1.0 - 0.5 * s, -(3.0 + 99.5 * s)))


def test_covariance_has_planar_terms_mirrored_and_out_of_plane_variances_not_zero():
    cov = np.diag([4e-6, 1e-6, 1e-4])
    full = base_covariance(cov, Pose(0.0, 0.0, 0.0), Mount((0.0, 0.0, 0.3)))
    assert full[0, 0] == pytest.approx(4e-6) and full[1, 1] == pytest.approx(1e-6) and full[5, 5] == pytest.approx(1e-4)
    assert all(full[i, i] > 0 for i in (2, 3, 4))
    # a lever arm turns heading uncertainty into position uncertainty across it
    assert base_covariance(cov, Pose(0.0, 0.0, 0.0), AHEAD)[:2, :2].trace() > full[:2, :2].trace()


def test_camera_extrinsics_are_seven_numbers_of_a_downward_camera():
    assert parse_mount("0.12 0 0.3 0.7071 -0.7071 0 0").translation == (0.12, 0.0, 0.3)
    with pytest.raises(UserError, match="seven numbers"):
        parse_mount("0.12 0 0.3")
    with pytest.raises(UserError, match="straight down"):
        parse_mount("0 0 0.3 0 0 0 1")       # identity: looking along base_link's +z, up


def test_se2_interpolation_follows_the_arc_and_leaves_gaps_and_ends_without_a_pose():
    # a robot turning on a circle of radius 1 m: halfway along SE(2)'s geodesic is on the circle
    a, b = Pose(1.0, 0.0, math.pi / 2), Pose(0.0, 1.0, math.pi)
    mid = interpolate(a, b, 0.5)
    assert (mid.x_m, mid.y_m, mid.yaw) == pytest.approx((math.cos(math.pi / 4), math.sin(math.pi / 4), 3 * math.pi / 4))
    track = PoseTrack([(0, a), (100, b), (1000, b)], max_gap_ns=500)
    assert track.at(0) is a and track.at(50) == mid
    assert track.at(-1) is None and track.at(1001) is None and track.at(600) is None
    assert (track.misses.outside, track.misses.in_gap) == (2, 1)


def _odometry(stamp, pose: Pose, frame="odom"):
    from support.mcap import typestore

    types = typestore().types
    sec, nsec = divmod(stamp, 1_000_000_000)
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec),
                                          frame_id=frame)
    vec = types["geometry_msgs/msg/Vector3"]
    q = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(pose.yaw / 2), w=math.cos(pose.yaw / 2))
    p = types["geometry_msgs/msg/Pose"](position=types["geometry_msgs/msg/Point"](x=pose.x_m, y=pose.y_m, z=0.0),
                                        orientation=q)
    zeros = np.zeros(36)
    return types["nav_msgs/msg/Odometry"](
        header=header, child_frame_id="base_link",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=zeros),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](linear=vec(x=0, y=0, z=0), angular=vec(x=0, y=0, z=0)),
            covariance=zeros))


def _tf_static(mount: Mount):
    from groundmap.datasets._frames import mount_transforms
    from groundmap.datasets._ros_encoding import Ros2Encoder

    return Ros2Encoder().tf_message(T0, mount_transforms(mount))


def robot_bag(path, *, mount: Mount | None, seconds: float = 1.0, odometry_hz: float = 20.0,
              camera_hz: float = 30.0, turn: float = 0.6, speed: float = 0.2):
    """A REP 103 robot driving an arc: ``/odom`` at its rate, pictures at theirs, the mount on /tf_static."""
    rng = np.random.default_rng(0)
    messages = []
    for k in range(int(seconds * odometry_hz) + 1):
        t = k / odometry_hz
        messages.append(("/odom", T0 + int(t * 1e9), cdr("nav_msgs/msg/Odometry", _odometry(
            T0 + int(t * 1e9), arc(t, turn, speed)))))
    for k in range(int(seconds * camera_hz)):
        stamp = T0 + int((k / camera_hz + 0.004) * 1e9)
        messages.append(("/cam", stamp, cdr("sensor_msgs/msg/CompressedImage",
                                            ros_compressed_image(stamp, jpeg(texture(rng, 24, 32))))))
    types = {"/odom": "nav_msgs/msg/Odometry", "/cam": "sensor_msgs/msg/CompressedImage"}
    if mount is not None:
        messages.insert(0, ("/tf_static", T0, _tf_static(mount)))
        types["/tf_static"] = "tf2_msgs/msg/TFMessage"
    write_bag(path, types, messages)


def arc(t: float, turn: float, speed: float) -> Pose:
    """base_link on an arc from the origin facing +x, turning left (counter-clockwise) at ``turn`` rad/s."""
    yaw = turn * t
    radius = speed / turn
    return Pose(radius * math.sin(yaw), radius * (1 - math.cos(yaw)), yaw)


@pytest.mark.parametrize("given", [False, True])
def test_a_robot_bag_reads_as_the_camera_pose_through_the_mount_at_each_picture(tmp_path, given):
    robot_bag(tmp_path / "r.mcap", mount=None if given else AHEAD)
    session = read_session(tmp_path / "r.mcap", mm_per_px=1.0, camera_extrinsics=AHEAD if given else None)
    assert len(session) == 30
    for frame in session.frames:
        t = (frame.stamp_ns - T0) / 1e9
        base = arc(t, 0.6, 0.2)
        # by hand: the camera 0.12 m along the heading, mirrored into the image floor
        want_x, want_y = base.x_m + 0.12 * math.cos(base.yaw), base.y_m + 0.12 * math.sin(base.yaw)
        assert frame.pose.x_m == pytest.approx(want_x, abs=1e-6)
        assert frame.pose.y_m == pytest.approx(-want_y, abs=1e-6)
        assert frame.pose.yaw == pytest.approx(math.pi / 2 - base.yaw, abs=1e-6)


def test_info_names_the_reading_and_the_mount(tmp_path, capsys):
    from groundmap.cli._main import main

    robot_bag(tmp_path / "r.mcap", mount=AHEAD)
    assert main(["info", str(tmp_path / "r.mcap"), "--mm-per-px", "1"]) == 0
    out = capsys.readouterr().out
    assert "poses read as rep103 (a robot's bag (REP 103))" in out and "/tf_static: base_link" in out
    assert "(0.120, 0.000, 0.300)" in out


def test_a_legacy_floor_frame_bag_reads_as_it_stands(tmp_path):
    from support.mcap import ros_pose_stamped

    messages = [("/pose", T0, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(T0, Pose(0.5, 0.25, 0.3)))),
                ("/cam", T0, cdr("sensor_msgs/msg/CompressedImage",
                                 ros_compressed_image(T0, jpeg(texture(np.random.default_rng(1), 24, 32)))))]
    write_bag(tmp_path / "f.mcap", {"/pose": "geometry_msgs/msg/PoseStamped",
                                    "/cam": "sensor_msgs/msg/CompressedImage"}, messages)
    pose = read_session(tmp_path / "f.mcap", mm_per_px=1.0).frames[0].pose
    assert (pose.x_m, pose.y_m, pose.yaw) == pytest.approx((0.5, 0.25, 0.3))


def test_odometry_at_10_hz_leaves_no_picture_without_a_pose_and_a_gap_is_said(tmp_path):
    robot_bag(tmp_path / "r.mcap", mount=AHEAD, odometry_hz=10.0)
    assert all(f.pose is not None for f in read_session(tmp_path / "r.mcap", mm_per_px=1.0).frames)
    with pytest.raises(UserError, match=r"30 image\(s\) have no pose on /odom \(30 in gaps over 50 ms"):
        read_session(tmp_path / "r.mcap", mm_per_px=1.0, max_pose_gap_ms=50)



def _ape_rmse(a, b) -> float:
    """Unaligned absolute position error (RMSE, metres) of two TUM trajectories matched by stamp, as
    ``evo_ape tum A B`` without ``-a``/``-s`` computes it."""
    by_stamp = dict(a)
    pairs = [(by_stamp[s], p) for s, p in b if s in by_stamp]
    assert pairs
    return math.sqrt(sum((p.x_m - q.x_m) ** 2 + (p.y_m - q.y_m) ** 2 for p, q in pairs) / len(pairs))


def test_export_tum_writes_base_link_in_map_as_the_robot_drove(tmp_path, capsys):
    from groundmap.cli._main import main
    from groundmap.datasets._tum import read_tum

    robot_bag(tmp_path / "r.mcap", mount=AHEAD)
    out = tmp_path / "odom.tum"
    assert main(["export", str(tmp_path / "r.mcap"), "--tum", str(out), "--poses", "odometry"]) == 0
    written = read_tum(out)
    planted = [(T0 + int(k / 20 * 1e9), arc(k / 20, 0.6, 0.2)) for k in range(21)]
    assert [s for s, _ in written] == [s for s, _ in planted]
    assert _ape_rmse(planted, written) < 1e-9               # no mirror, no lever arm left in
    for (_, want), (_, got) in zip(planted, written):
        assert math.remainder(got.yaw - want.yaw, math.tau) == pytest.approx(0.0, abs=1e-9)
    # the frames' poses (the truth of a recorded session) in the same frame: base_link, not the camera
    truth = tmp_path / "truth.tum"
    assert main(["export", str(tmp_path / "r.mcap"), "--tum", str(truth)]) == 0
    frames = read_tum(truth)
    assert len(frames) == 30
    for stamp, pose in frames:
        want = arc((stamp - T0) / 1e9, 0.6, 0.2)
        assert (pose.x_m, pose.y_m) == pytest.approx((want.x_m, want.y_m), abs=1e-6)


def test_a_session_groundmap_writes_says_its_poses_are_the_floors_and_reads_so(tmp_path, capsys):
    from groundmap.cli._main import main
    from groundmap.datasets._mcap_io import load_bag, write_session
    from groundmap.datasets._session import Frame, Session

    image = texture(np.random.default_rng(2), 24, 32)
    # copied from a session read as a robot's (its metadata says rep103), its poses now the image floor's
    session = Session([Frame(0, T0, image, Pose(0.5, 0.25, 0.3))], 1.0, "survey", {"frames": "rep103"})
    write_session(session, tmp_path / "s.mcap")
    assert load_bag(tmp_path / "s.mcap").metadata["groundmap"]["frames"].strip('"') == "floor"
    pose = read_session(tmp_path / "s.mcap").frames[0].pose
    assert (pose.x_m, pose.y_m, pose.yaw) == pytest.approx((0.5, 0.25, 0.3))
    assert main(["info", str(tmp_path / "s.mcap")]) == 0
    assert "poses read as floor (as its groundmap record says)" in capsys.readouterr().out


def test_export_of_a_bag_without_its_scale_prints_a_record_back_line_that_asks_for_it(tmp_path, capsys):
    from groundmap.cli._main import main

    robot_bag(tmp_path / "r.mcap", mount=AHEAD)
    assert main(["export", str(tmp_path / "r.mcap"), "--out", str(tmp_path / "frames")]) == 0
    out = capsys.readouterr().out
    assert "record images" in out and "--mm-per-px MM_PER_PX" in out and "put the pictures' millimetres" in out
