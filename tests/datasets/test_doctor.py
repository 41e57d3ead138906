"""``groundmap doctor``: sound sessions pass, each planted problem is named, unreadable is exit 2."""

from __future__ import annotations

import json

import numpy as np

from groundmap.cli._main import main
from groundmap.datasets import Pose, write_session
from groundmap.datasets._doctor import diagnose
from support.mcap import (
    STEP,
    T0,
    cdr,
    jpeg,
    planted_session,
    ros_compressed_image,
    ros_pose_stamped,
    texture,
    write_bag,
)


def _failed(report) -> set[str]:
    return {c.name for c in report.checks if not c.ok}


def test_a_session_we_wrote_is_sound(tmp_path, capsys):
    write_session(planted_session(6, height=24, width=32), tmp_path / "s.mcap")
    assert diagnose(tmp_path / "s.mcap").sound
    assert main(["doctor", str(tmp_path / "s.mcap")]) == 0
    assert capsys.readouterr().out.startswith(f"{tmp_path / 's.mcap'}: sound")


def _bag(path, *, stamps, pose_stamps, sizes=None, bad=(), metadata=None):
    rng = np.random.default_rng(0)
    messages = []
    for k, stamp in enumerate(stamps):
        h, w = (sizes or {}).get(k, (24, 32))
        data = b"\xff\xd8 not a jpeg \xff\xd9" if k in bad else jpeg(texture(rng, h, w))
        messages.append(("/cam", T0 + k * STEP, cdr("sensor_msgs/msg/CompressedImage", ros_compressed_image(stamp, data))))
    for k, stamp in enumerate(pose_stamps):
        messages.append(("/pose", T0 + k * STEP, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(stamp, Pose(k, 0)))))
    write_bag(path, {"/cam": "sensor_msgs/msg/CompressedImage", "/pose": "geometry_msgs/msg/PoseStamped"},
              messages, metadata=metadata)


def test_doctor_names_each_planted_problem(tmp_path, capsys):
    stamps = [T0 + k * STEP for k in range(5)]
    stamps[3] = stamps[2]  # a repeated image stamp
    pose_stamps = [T0 + k * STEP for k in range(4)]  # the last image has no pose
    _bag(tmp_path / "p.mcap", stamps=stamps, pose_stamps=pose_stamps, sizes={1: (30, 40)}, bad={0})
    report = diagnose(tmp_path / "p.mcap")
    assert _failed(report) == {"images", "image size", "pairing", "image stamps", "scale"}
    assert main(["doctor", str(tmp_path / "p.mcap"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["sound"] is False
    # Giving the scale fixes that check only.
    assert "scale" not in _failed(diagnose(tmp_path / "p.mcap", mm_per_px=1.25))


def test_doctor_flags_missing_poses_and_poses_going_back(tmp_path):
    _bag(tmp_path / "back.mcap", stamps=[T0 + k * STEP for k in range(3)],
         pose_stamps=[T0, T0 + 2 * STEP, T0 + STEP], metadata={"mm_per_px": "1.25", "role": "survey"})
    assert _failed(diagnose(tmp_path / "back.mcap")) == {"pose stamps"}
    rng = np.random.default_rng(1)
    write_bag(tmp_path / "np.mcap", {"/cam": "sensor_msgs/msg/CompressedImage"},
              [("/cam", T0, cdr("sensor_msgs/msg/CompressedImage", ros_compressed_image(T0, jpeg(texture(rng, 8, 8)))))],
              metadata={"mm_per_px": "1.25"})
    assert _failed(diagnose(tmp_path / "np.mcap")) == {"schemas"}


def test_doctor_of_a_truncated_file_is_1_and_of_garbage_is_2(tmp_path, capsys):
    write_session(planted_session(12, height=64, width=80), tmp_path / "s.mcap", image_format="png",
                  chunk_size=16 * 1024)
    data = (tmp_path / "s.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])
    assert main(["doctor", str(tmp_path / "cut.mcap")]) == 1
    assert "FAIL  file:" in capsys.readouterr().out
    (tmp_path / "junk.mcap").write_bytes(b"\x00" * 100)
    assert main(["doctor", str(tmp_path / "junk.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "junk.mcap: not an MCAP file" in err[0]


def test_doctor_flags_gray_mixed_with_colour(tmp_path):
    session = planted_session(4, height=24, width=32)
    session.frames[2].image = session.frames[2].image[:, :, 0].copy()   # one gray frame among colour ones
    write_session(session, tmp_path / "m.mcap", image_format="png")
    report = diagnose(tmp_path / "m.mcap")
    assert _failed(report) == {"image depth"}
    detail = next(c.detail for c in report.checks if c.name == "image depth")
    assert "colour (3)" in detail and "gray (1)" in detail


def test_doctor_flags_a_rosbag2_folder_mixing_a_survey_and_queries(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    write_session(planted_session(4, height=24, width=32), bag / "bag_0.mcap")
    queries = planted_session(3, height=24, width=32, role="queries", seed=1)
    for frame in queries.frames:
        frame.stamp_ns += 10 * STEP
    write_session(queries, bag / "bag_1.mcap")
    report = diagnose(bag)
    assert _failed(report) == {"role"}
    assert "bag_0.mcap: survey, bag_1.mcap: queries" in next(c.detail for c in report.checks if c.name == "role")


def test_a_plain_folder_of_sessions_is_not_read_as_one(tmp_path, capsys):
    for name, role in (("survey", "survey"), ("queries", "queries")):
        write_session(planted_session(3, height=24, width=32, role=role), tmp_path / f"{name}.mcap")
    assert main(["doctor", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no metadata.yaml" in err and "queries.mcap, survey.mcap" in err
