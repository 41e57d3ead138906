"""``groundmap info``: what a session holds, for people and as JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import Pose, write_session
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


def _info_json(capsys, *args) -> dict:
    assert main(["info", *map(str, args), "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    return json.loads(out[0])


def test_info_json_of_our_session(tmp_path, capsys):
    session = planted_session(6, height=24, width=32)
    write_session(session, tmp_path / "s.mcap")
    info = _info_json(capsys, tmp_path / "s.mcap")
    assert {k: info[k] for k in ("frames", "width", "height", "mm_per_px", "role", "image_topic", "pose_topic")} == \
        {"frames": 6, "width": 32, "height": 24, "mm_per_px": 1.25, "role": "survey",
         "image_topic": "/camera/image/compressed", "pose_topic": "/robot/pose"}
    xs = [f.pose.x_m for f in session.frames]
    assert info["pose_extent"]["x_min_m"] == pytest.approx(min(xs))
    assert info["pose_extent"]["x_max_m"] == pytest.approx(max(xs))
    assert info["complete"] and info["meta"]["floor"] == "parquet"


def test_info_text_names_topics_and_scale(tmp_path, capsys):
    write_session(planted_session(3, height=24, width=32), tmp_path / "s.mcap")
    assert main(["info", str(tmp_path / "s.mcap"), "--mm-per-px", "0.8"]) == 0
    out = capsys.readouterr().out
    assert "/camera/image/compressed  sensor_msgs/msg/CompressedImage [cdr]  3 msgs  <- images" in out
    assert "0.8 mm/px (from argument)" in out and "32×24" in out


def test_info_reads_a_rosbag2_folder_written_by_rosbags(tmp_path, capsys):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.LATEST)
    rng = np.random.default_rng(8)
    bag = tmp_path / "robot_bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        cam = writer.add_connection("/down/image/compressed", "sensor_msgs/msg/CompressedImage", typestore=store)
        pose = writer.add_connection("/pose", "geometry_msgs/msg/PoseStamped", typestore=store)
        for k in range(4):
            stamp = T0 + k * STEP
            writer.write(cam, stamp, cdr("sensor_msgs/msg/CompressedImage",
                                         ros_compressed_image(stamp, jpeg(texture(rng, 30, 40)))))
            writer.write(pose, stamp, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(stamp, Pose(k, -k))))
    info = _info_json(capsys, bag)
    assert info["frames"] == 4 and (info["width"], info["height"]) == (40, 30)
    assert info["mm_per_px"] is None and info["role"] == ""
    assert info["image_topic"] == "/down/image/compressed" and info["pose_topic"] == "/pose"
    assert info["pose_extent"]["y_min_m"] == pytest.approx(-3)


def test_info_topic_override(tmp_path, capsys):
    rng = np.random.default_rng(9)
    messages = []
    for k in range(3):
        stamp = T0 + k * STEP
        messages += [("/a", stamp, cdr("sensor_msgs/msg/CompressedImage",
                                       ros_compressed_image(stamp, jpeg(texture(rng, 20, 30))))),
                     ("/b", stamp, cdr("sensor_msgs/msg/CompressedImage",
                                       ros_compressed_image(stamp, jpeg(texture(rng, 10, 12))))),
                     ("/odom_a", stamp, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(stamp, Pose(k, 0)))),
                     ("/odom_b", stamp, cdr("geometry_msgs/msg/PoseStamped",
                                            ros_pose_stamped(stamp, Pose(10 + k, 0))))]
    topics = {"/a": "sensor_msgs/msg/CompressedImage", "/b": "sensor_msgs/msg/CompressedImage",
              "/odom_a": "geometry_msgs/msg/PoseStamped", "/odom_b": "geometry_msgs/msg/PoseStamped"}
    write_bag(tmp_path / "two.mcap", topics, messages)
    assert main(["info", str(tmp_path / "two.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "several image topics (/a, /b); pass --image-topic" in err[0]
    info = _info_json(capsys, tmp_path / "two.mcap", "--image-topic", "/b", "--pose-topic", "/odom_b")
    assert (info["width"], info["height"]) == (12, 10)
    assert info["pose_extent"]["x_min_m"] == pytest.approx(10)


def test_info_of_bad_files_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "text.mcap").write_text("hello, I am not a bag\n" * 20)
    for name in ("empty.mcap", "text.mcap", "nope.mcap"):
        assert main(["info", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("groundmap: error: ") and name in err[0]


def test_info_warns_in_one_line_about_a_truncated_file(tmp_path, capsys):
    write_session(planted_session(12, height=64, width=80), tmp_path / "s.mcap", image_format="png",
                  chunk_size=16 * 1024)
    data = (tmp_path / "s.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: int(len(data) * 0.6)])
    info = _info_json(capsys, tmp_path / "cut.mcap")
    assert 4 <= info["frames"] < 12 and not info["complete"] and info["lost_bytes"] > 0
    main(["info", str(tmp_path / "cut.mcap")])
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("groundmap: warning: ") for line in err)
    assert "bytes unreadable" in err[0]
