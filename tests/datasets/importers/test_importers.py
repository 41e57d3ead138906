"""Importers of public datasets: fixtures written in each format, planted poses back within 0.1 px."""

import math

import cv2
import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import read_session

W, H = 160, 120
MM_PER_PX = 0.25
# planted poses: image centre in map pixels and yaw (radians)
PLANTED = [(200.0, 150.0, 0.0), (260.5, 170.25, 0.3), (330.0, 240.0, math.pi), (240.75, 300.5, -2.0)]


@pytest.fixture(scope="module")
def floor_map():
    rng = np.random.default_rng(7)
    noise = cv2.GaussianBlur(rng.random((480, 600)).astype(np.float32), (0, 0), 2.0)
    return cv2.normalize(noise, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def _image_to_map(x, y, yaw):
    """The 3×3 image-to-map transform whose image centre lies at (x, y) map px, turned by yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, -s], [s, c]])
    top_left = np.array([x, y]) - rotation @ np.array([(W - 1) / 2, (H - 1) / 2])
    return np.array([[c, -s, top_left[0]], [s, c, top_left[1]], [0, 0, 1]])


def _cut(floor_map, transform):
    return cv2.warpAffine(floor_map, transform[:2], (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)


def _pose_line(transform):
    return " ".join(f"{v:.12g}" for v in transform.reshape(-1))


def _check_poses(session, planted, floor_map):
    assert len(session) == len(planted) and session.mm_per_px == MM_PER_PX
    for frame, (x, y, yaw) in zip(session.frames, planted):
        px = np.array([frame.pose.x_m, frame.pose.y_m]) * 1000 / MM_PER_PX
        assert np.abs(px - (x, y)).max() < 0.1
        assert abs(math.remainder(frame.pose.yaw - yaw, 2 * math.pi)) < 1e-6
        # the pose says where the picture is: cutting the map there gives the picture back
        again = _cut(floor_map, _image_to_map(*px, frame.pose.yaw))
        assert np.abs(again.astype(int) - frame.image.astype(int)).mean() < 0.5


def test_hdground_pose_file_imports_and_skips_unverified_poses(tmp_path, floor_map, capsys):
    (tmp_path / "images").mkdir()
    lines = []
    for k, pose in enumerate(PLANTED):
        t = _image_to_map(*pose)
        cv2.imwrite(str(tmp_path / "images" / f"HDG1_t003_ref_s0001_c01_i{k:07d}.png"), _cut(floor_map, t))
        lines += [f"images/HDG1_t003_ref_s0001_c01_i{k:07d}.png", _pose_line(t)]
    lines += ["images/HDG1_t003_ref_s0001_c01_i0000099.png", "* " + _pose_line(_image_to_map(10, 10, 0))]
    (tmp_path / "database.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "hd.mcap"
    assert main(["import", "hdground", str(tmp_path / "database.txt"), "--mm-per-px", str(MM_PER_PX),
                 "--out", str(out), "--quiet"]) == 0
    assert "skipped 1 unverified" in capsys.readouterr().err
    session = read_session(out)
    _check_poses(session, PLANTED, floor_map)
    assert session.role == "survey" and session.meta["source"]["unverified_skipped"] == 1
    assert main(["import", "hdground", str(tmp_path / "database.txt"), "--out", str(out), "--force"]) == 2
    assert "--mm-per-px" in capsys.readouterr().err


def test_microgps_folder_imports_with_the_scale_of_its_calibration(tmp_path, floor_map):
    (tmp_path / "image").mkdir()
    lines = []
    for k, pose in enumerate(PLANTED):
        t = _image_to_map(*pose)
        cv2.imwrite(str(tmp_path / "image" / f"frame{k:06d}.png"), _cut(floor_map, t))
        # Micro-GPS's transforms put a pixel's centre at (u + 0.5, v + 0.5), so its image centre at (W/2, H/2)
        corner = t @ np.array([[1, 0, -0.5], [0, 1, -0.5], [0, 0, 1]])
        lines += [f"image/frame{k:06d}.png", _pose_line(corner)]
    (tmp_path / "database.txt").write_text("\n".join(lines) + "\n")
    (tmp_path / "robot_camera_calibration.txt").write_text(f"1 0 0\n0 1 0\n{MM_PER_PX}\n")
    out = tmp_path / "mgps.mcap"
    assert main(["import", "microgps", str(tmp_path), "--out", str(out), "--role", "queries", "--quiet"]) == 0
    session = read_session(out)
    _check_poses(session, PLANTED, floor_map)
    assert session.role == "queries"


def _tum_line(stamp: float, x: float, y: float, yaw: float, optical: bool) -> str:
    """A TUM pose of the camera that sees the image at floor pose (x, y, yaw) in map pixels.

    ``optical``: a z-up world and an optical-frame camera looking down it, rolled 180° about x, so the
    world's y is the floor's -y and the quaternion is Rz(-yaw)·Rx(180°).
    """
    mm = MM_PER_PX / 1000
    if optical:
        return (f"{stamp:.6f} {x * mm:.12g} {-y * mm:.12g} 0.3 "
                f"{math.cos(-yaw / 2):.15g} {math.sin(-yaw / 2):.15g} 0 0")
    return f"{stamp:.6f} {x * mm:.12g} {y * mm:.12g} 0.1 0 0 {math.sin(yaw / 2):.15g} {math.cos(yaw / 2):.15g}"


@pytest.mark.parametrize("optical", [False, True], ids=["z-down world", "optical camera in a z-up world"])
def test_tum_trajectory_with_an_image_list_imports_by_time(tmp_path, floor_map, capsys, optical):
    (tmp_path / "rgb").mkdir()
    names, times, lines = [], [], ["# timestamp tx ty tz qx qy qz qw"]
    for k, (x, y, yaw) in enumerate(PLANTED + [(250.0, 250.0, 0.0)]):
        name = f"{k + 1:05d}.png"
        cv2.imwrite(str(tmp_path / "rgb" / name), _cut(floor_map, _image_to_map(x, y, yaw)))
        names.append(name)
        stamp = 1700000000.0 + 0.1 * k
        times.append(f"{stamp:.6f}")
        if k < len(PLANTED):       # the last image has no pose near its time
            lines.append(_tum_line(stamp + 0.004, x, y, yaw, optical))
    lines.append(_tum_line(1700000009.0, 0, 0, 0, optical))
    (tmp_path / "image_names.txt").write_text("\n".join(names) + "\n")
    (tmp_path / "times.txt").write_text("\n".join(times) + "\n")
    (tmp_path / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "tum.mcap"
    assert main(["import", "tum", str(tmp_path), "--mm-per-px", str(MM_PER_PX), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "skipped 1 image(s) without a trajectory pose" in err
    assert ("rolled 180°" in err) == optical
    session = read_session(out)
    _check_poses(session, PLANTED, floor_map)
    assert session.frames[1].stamp_ns == 1_700_000_000_100_000_000
    assert session.meta["source"]["y_mirrored"] == optical and session.meta["path"] == "free"


def test_tum_refuses_a_camera_that_does_not_look_down_and_a_mixed_file(tmp_path):
    from groundmap.datasets import UserError
    from groundmap.datasets._tum import read_tum

    tilted = tmp_path / "tilted.txt"   # 45° pitch
    tilted.write_text(f"1.0 0 0 0 0 {math.sin(math.pi / 8):.12g} 0 {math.cos(math.pi / 8):.12g}\n")
    with pytest.raises(UserError, match="tilted.txt:1: the camera is tilted 45°"):
        read_tum(tilted)
    mixed = tmp_path / "mixed.txt"
    mixed.write_text("1.0 0 0 0 0 0 0 1\n2.0 0 0 0 1 0 0 0\n")
    with pytest.raises(UserError, match="mixed.txt:2: .*at line 1"):
        read_tum(mixed)


@pytest.mark.parametrize("content, why", [
    ("images/a.png\n1 0 0 0 1 0 0 0\n", "database.txt:2: 8 numbers"),
    ("images/a.png\n2 0 0 0 2 0 0 0 1\n", "database.txt:2: .*not a rotation"),
    ("1 0 0 0 1 0 0 0 1\n", "database.txt:1: a pose without an image path"),
    ("images/a.png\n1 0 0 0 1 0 0 0 1\nimages/b.png\n", "database.txt:3: image images/b.png has no pose"),
    ("images/a.png\n", "images/a.png: no such image"),
])
def test_bad_pose_files_name_the_line(tmp_path, capsys, content, why):
    (tmp_path / "database.txt").write_text(content)
    assert main(["import", "hdground", str(tmp_path / "database.txt"), "--mm-per-px", "1",
                 "--out", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and __import__("re").search(why, err)
    assert not (tmp_path / "x.mcap").exists()


def test_microgps_refuses_hd_grounds_unverified_mark_and_a_missing_scale(tmp_path, capsys):
    (tmp_path / "database.txt").write_text("image/a.png\n* 1 0 0 0 1 0 0 0 1\n")
    assert main(["import", "microgps", str(tmp_path), "--mm-per-px", "1", "--out", str(tmp_path / "x.mcap")]) == 2
    assert "unverified mark" in capsys.readouterr().err
    assert main(["import", "microgps", str(tmp_path), "--out", str(tmp_path / "x.mcap")]) == 2
    assert "pass --mm-per-px" in capsys.readouterr().err


def test_a_folder_given_for_a_pose_file_is_named_as_such(tmp_path, capsys):
    (tmp_path / "database.txt").write_text("")
    assert main(["import", "hdground", str(tmp_path), "--mm-per-px", "1", "--out", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert "is a folder; give the pose file inside it (database.txt)" in err and "Is a directory" not in err


def test_a_query_list_without_poses_reads_as_a_session(tmp_path, floor_map):
    (tmp_path / "images").mkdir()
    for k in range(2):
        cv2.imwrite(str(tmp_path / "images" / f"q{k}.png"), _cut(floor_map, _image_to_map(200 + 20 * k, 200, 0)))
    (tmp_path / "test.test").write_text("images/q0.png\nimages/q1.png\n")
    out = tmp_path / "q.mcap"
    assert main(["import", "microgps", str(tmp_path / "test.test"), "--mm-per-px", "1", "--out", str(out),
                 "--quiet"]) == 0
    session = read_session(out)
    assert len(session) == 2 and session.role == "queries" and all(f.pose is None for f in session.frames)


def test_groundslam_image_0_and_a_body_trajectory_in_a_z_up_world(tmp_path, floor_map, capsys):
    """A robot body in a z-up world (REP 103): its (x, y) is the image floor's (x, -y), and with the camera
    straight over it, image top forward, a body heading θ is an image-floor yaw of 90° - θ."""
    (tmp_path / "image_0").mkdir()
    names, times, lines = [], [], []
    mm = MM_PER_PX / 1000
    for k, (x, y, yaw) in enumerate(PLANTED):
        cv2.imwrite(str(tmp_path / "image_0" / f"{k:05d}.png"), _cut(floor_map, _image_to_map(x, y, yaw)))
        names.append(f"{k:05d}.png")
        times.append(f"{10 + k:.6f}")
        heading = math.pi / 2 - yaw
        lines.append(f"{10 + k:.6f} {x * mm:.12g} {-y * mm:.12g} 0 0 0 {math.sin(heading / 2):.15g} "
                     f"{math.cos(heading / 2):.15g}")
    (tmp_path / "image_names.txt").write_text("\n".join(names) + "\n")
    (tmp_path / "times.txt").write_text("\n".join(times) + "\n")
    (tmp_path / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "body.mcap"
    assert main(["import", "tum", str(tmp_path), "--mm-per-px", str(MM_PER_PX), "--body-frame", "--out", str(out),
                 "--quiet"]) == 0
    assert "--body-frame" in capsys.readouterr().err
    _check_poses(read_session(out), PLANTED, floor_map)
    # read as camera poses (no --body-frame), the same file is mirrored: said, and far off
    assert main(["import", "tum", str(tmp_path), "--mm-per-px", str(MM_PER_PX), "--out", str(tmp_path / "c.mcap"),
                 "--quiet"]) == 0
    assert "need --body-frame" in capsys.readouterr().err
