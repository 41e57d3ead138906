"""Sessions in MCAP: our files round-trip, other tools read them, we read other tools' bags."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundmap.datasets import Pose, Session, UserError, read_session, write_session
from groundmap.datasets import _ros_messages as ros_messages
from groundmap.datasets._mcap_io import IMAGE_TOPIC, POSE_TOPIC, Ros2Writer, SessionWarning, SessionWriter, load_bag
from groundmap.datasets._ros_messages import DEFINITIONS
from support.mcap import (
    STEP,
    T0,
    cdr,
    foxglove_json,
    foxglove_pose,
    jpeg,
    planted_session,
    ros_compressed_image,
    ros_odometry,
    ros_pose_stamped,
    ros_raw_image,
    texture,
    write_bag,
)


def _assert_poses_equal(got: Session, want: Session, tol: float = 1e-9) -> None:
    for g, w in zip(got.frames, want.frames, strict=True):
        assert g.pose is not None
        assert g.pose.x_m == pytest.approx(w.pose.x_m, abs=tol)
        assert g.pose.y_m == pytest.approx(w.pose.y_m, abs=tol)
        assert math.remainder(g.pose.yaw - w.pose.yaw, math.tau) == pytest.approx(0, abs=1e-9)


# ---------------------------------------------------------------- our own files

@pytest.mark.parametrize("gray", [False, True])
def test_png_round_trip_is_pixel_exact(tmp_path, gray):
    session = planted_session(7, gray=gray)
    write_session(session, tmp_path / "s.mcap", image_format="png")
    got = read_session(tmp_path / "s.mcap")
    assert len(got) == 7
    assert [f.index for f in got.frames] == list(range(7))
    assert [f.stamp_ns for f in got.frames] == [f.stamp_ns for f in session.frames]
    for g, w in zip(got.frames, session.frames):
        np.testing.assert_array_equal(g.image, w.image)
    _assert_poses_equal(got, session)
    assert got.mm_per_px == 1.25 and got.role == "survey"
    assert got.meta == session.meta


def test_jpeg_round_trip_is_close(tmp_path):
    session = planted_session(5, seed=3)
    write_session(session, tmp_path / "s.mcap", image_format="jpeg", jpeg_quality=95)
    got = read_session(tmp_path / "s.mcap")
    for g, w in zip(got.frames, session.frames, strict=True):
        assert g.image.shape == w.image.shape and g.image.dtype == np.uint8
        assert np.abs(g.image.astype(int) - w.image).mean() < 4
    _assert_poses_equal(got, session)


def test_rosbags_anyreader_reads_our_file(tmp_path):
    from rosbags.highlevel import AnyReader

    session = planted_session(6)
    write_session(session, tmp_path / "s.mcap")
    with AnyReader([tmp_path / "s.mcap"]) as reader:
        counts = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        assert counts == {IMAGE_TOPIC: ("sensor_msgs/msg/CompressedImage", 6),
                          POSE_TOPIC: ("geometry_msgs/msg/PoseStamped", 6)}
        poses = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                 if c.topic == POSE_TOPIC]
    assert [p.header.frame_id for p in poses] == ["floor"] * 6
    assert poses[3].pose.position.x == pytest.approx(session.frames[3].pose.x_m)
    assert 2 * math.atan2(poses[3].pose.orientation.z, poses[3].pose.orientation.w) == \
        pytest.approx(session.frames[3].pose.yaw)


def test_our_schema_texts_parse_with_mcap_ros2_and_decode_our_bytes(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    session = planted_session(3)
    write_session(session, tmp_path / "s.mcap")
    with open(tmp_path / "s.mcap", "rb") as f:
        decoded = [(c.topic, m) for _, c, _, m in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages()]
    poses = [m for t, m in decoded if t == POSE_TOPIC]
    assert poses[2].pose.position.y == pytest.approx(session.frames[2].pose.y_m)
    from mcap_ros2._dynamic import generate_dynamic

    for name, text in DEFINITIONS.items():
        assert name in generate_dynamic(name, text)


def _pymcap_cli() -> Path:
    exe = Path(sys.executable).with_name("pymcap-cli")
    if not exe.exists():
        pytest.skip("pymcap-cli is not installed (pip install -e .[test])")
    return exe


def test_pymcap_cli_doctor_passes(tmp_path):
    write_session(planted_session(8), tmp_path / "s.mcap")
    done = subprocess.run([str(_pymcap_cli()), "doctor", str(tmp_path / "s.mcap")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "passed" in done.stdout


def test_writer_refuses_stamps_that_do_not_increase(tmp_path):
    session = planted_session(2)
    session.frames[1].stamp_ns = session.frames[0].stamp_ns
    with pytest.raises(UserError, match="stamps must increase"):
        write_session(session, tmp_path / "s.mcap")
    assert not (tmp_path / "s.mcap").exists()  # atomic: nothing left under the real name


def test_write_session_failure_leaves_the_old_file_whole(tmp_path):
    write_session(planted_session(3), tmp_path / "s.mcap")
    before = (tmp_path / "s.mcap").read_bytes()
    bad = planted_session(3)
    bad.frames[2].image = bad.frames[2].image.astype(np.float32)
    with pytest.raises(UserError, match="frame 2"):
        write_session(bad, tmp_path / "s.mcap")
    assert (tmp_path / "s.mcap").read_bytes() == before
    assert list(tmp_path.iterdir()) == [tmp_path / "s.mcap"]


def test_writer_closes_cleanly_on_keyboard_interrupt(tmp_path):
    session = planted_session(4)
    with pytest.raises(KeyboardInterrupt):
        with SessionWriter(tmp_path / "s.mcap", role="survey", mm_per_px=1.25) as writer:
            for frame in session.frames[:3]:
                writer.add(frame)
            raise KeyboardInterrupt
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a finished file: no warning
        assert len(read_session(tmp_path / "s.mcap")) == 3


# ---------------------------------------------------------------- crash safety

def test_killed_writer_keeps_every_frame_of_its_complete_chunks(tmp_path):
    """Copy the file while the writer is still open: that is what a SIGKILL leaves on disk."""
    session = planted_session(40, height=96, width=128)
    writer = SessionWriter(tmp_path / "live.mcap", role="survey", mm_per_px=1.25, image_format="png",
                           chunk_size=64 * 1024)
    for frame in session.frames:
        writer.add(frame)
    shutil.copy(tmp_path / "live.mcap", tmp_path / "killed.mcap")
    writer.close()
    with pytest.warns(SessionWarning, match="did not finish|unreadable"):
        got = read_session(tmp_path / "killed.mcap")
    # ~37 kB per PNG frame: every complete 64 KiB chunk holds ~2 frames; at most one chunk is missing.
    assert 30 <= len(got) < 40
    for g, w in zip(got.frames, session.frames):
        np.testing.assert_array_equal(g.image, w.image)
    assert all(f.pose is not None for f in got.frames)


def test_truncated_file_reads_what_is_intact_and_says_how_much_was_lost(tmp_path):
    session = planted_session(30, height=96, width=128)
    write_session(session, tmp_path / "s.mcap", image_format="png", chunk_size=32 * 1024)
    data = (tmp_path / "s.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[:len(data) // 2])
    with pytest.warns(SessionWarning, match=r"bytes unreadable"):
        got = read_session(tmp_path / "cut.mcap")
    assert 10 <= len(got) <= 15
    np.testing.assert_array_equal(got.frames[-1].image, session.frames[len(got) - 1].image)


def test_damaged_chunk_costs_only_its_own_frames(tmp_path):
    session = planted_session(30, height=96, width=128)
    write_session(session, tmp_path / "s.mcap", image_format="png", chunk_size=32 * 1024)
    data = bytearray((tmp_path / "s.mcap").read_bytes())
    middle = len(data) // 2
    data[middle:middle + 16] = bytes(16)
    (tmp_path / "bad.mcap").write_bytes(bytes(data))
    with pytest.warns(SessionWarning, match="damaged"):
        got = read_session(tmp_path / "bad.mcap")
    assert 25 <= len(got) < 30  # one chunk (~1-2 frames) lost
    stamps = {f.stamp_ns for f in session.frames}
    by_stamp = {f.stamp_ns: f for f in session.frames}
    for g in got.frames:
        assert g.stamp_ns in stamps
        np.testing.assert_array_equal(g.image, by_stamp[g.stamp_ns].image)
    assert got.frames[-1].stamp_ns == session.frames[-1].stamp_ns  # frames after the damage survive


# ---------------------------------------------------------------- other writers

@pytest.mark.parametrize("pose_type", ["geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry"])
def test_rosbag2_folder_written_by_rosbags(tmp_path, pose_type):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.LATEST)
    session = planted_session(5)
    bag = tmp_path / "bag"
    make = ros_pose_stamped if pose_type.endswith("PoseStamped") else ros_odometry
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        cam = writer.add_connection("/cam/compressed", "sensor_msgs/msg/CompressedImage", typestore=store)
        odo = writer.add_connection("/odom", pose_type, typestore=store)
        for f in session.frames:
            # The pose arrives 3 ms after the image (its header stamp is the image's).
            writer.write(odo, f.stamp_ns + 3_000_000,
                         store.serialize_cdr(make(f.stamp_ns, f.pose), pose_type))
            writer.write(cam, f.stamp_ns + 1_000_000,
                         store.serialize_cdr(ros_compressed_image(f.stamp_ns, jpeg(f.image)),
                                             "sensor_msgs/msg/CompressedImage"))
    assert (bag / "metadata.yaml").exists()
    got = read_session(bag, mm_per_px=1.25)
    assert len(got) == 5 and got.mm_per_px == 1.25 and got.role == ""
    assert [f.stamp_ns for f in got.frames] == [f.stamp_ns for f in session.frames]
    _assert_poses_equal(got, session)


@pytest.mark.parametrize("encoding", ["mono8", "rgb8", "bgr8", "mono16", "bgra8"])
def test_raw_ros_images(tmp_path, encoding):
    rng = np.random.default_rng(1)
    bgr = texture(rng, 24, 32)
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    pixels, want = {
        "mono8": (gray, gray),
        "rgb8": (bgr[:, :, ::-1], bgr),
        "bgr8": (bgr, bgr),
        "mono16": (gray.astype(np.uint16) * 257, gray),
        "bgra8": (cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA), bgr),
    }[encoding]
    messages = []
    for k in range(3):
        messages.append(("/pose", T0 + k * STEP, cdr("geometry_msgs/msg/PoseStamped",
                                                      ros_pose_stamped(T0 + k * STEP, Pose(k, 0, 0)))))
        messages.append(("/image", T0 + k * STEP, cdr("sensor_msgs/msg/Image",
                                                       ros_raw_image(T0 + k * STEP, pixels, encoding,
                                                                     bigendian=k == 1))))
    write_bag(tmp_path / "raw.mcap", {"/image": "sensor_msgs/msg/Image", "/pose": "geometry_msgs/msg/PoseStamped"},
              messages)
    got = read_session(tmp_path / "raw.mcap")
    assert len(got) == 3
    for f in got.frames:
        np.testing.assert_array_equal(f.image, want)
    assert [f.pose.x_m for f in got.frames] == [0, 1, 2]


@pytest.mark.parametrize("image_schema", ["foxglove.CompressedImage", "foxglove.RawImage"])
def test_foxglove_json_messages(tmp_path, image_schema):
    rng = np.random.default_rng(2)
    images = [texture(rng, 24, 32) for _ in range(3)]
    messages = []
    for k, image in enumerate(images):
        stamp = T0 + k * STEP
        if image_schema == "foxglove.CompressedImage":
            data = foxglove_json(image_schema, stamp, format="png",
                                 data=cv2.imencode(".png", image)[1].tobytes())
        else:
            data = foxglove_json(image_schema, stamp, width=32, height=24, encoding="rgb8", step=96,
                                 data=np.ascontiguousarray(image[:, :, ::-1]).tobytes())
        messages.append(("/cam", stamp, data))
        messages.append(("/pose", stamp + 2_000_000,
                         foxglove_json("foxglove.PoseInFrame", stamp,
                                       pose=foxglove_pose(Pose(0.1 * k, 0.2, 0.3)))))
    write_bag(tmp_path / "fox.mcap", {"/cam": image_schema, "/pose": "foxglove.PoseInFrame"},
              messages, profile="")
    got = read_session(tmp_path / "fox.mcap", mm_per_px=2.0)
    assert len(got) == 3 and got.mm_per_px == 2.0
    for f, image in zip(got.frames, images):
        np.testing.assert_array_equal(f.image, image)
        assert f.pose.yaw == pytest.approx(0.3)
    assert got.frames[2].pose.x_m == pytest.approx(0.2)


# ---------------------------------------------------------------- topics, pairing, scale

def _two_camera_bag(path: Path) -> list[np.ndarray]:
    rng = np.random.default_rng(4)
    images = [texture(rng, 24, 32) for _ in range(4)]
    messages = []
    for k, image in enumerate(images):
        stamp = T0 + k * STEP
        messages.append(("/pose", stamp, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(stamp, Pose(k, 0)))))
        messages.append(("/front", stamp, cdr("sensor_msgs/msg/CompressedImage",
                                              ros_compressed_image(stamp, jpeg(255 - image)))))
        messages.append(("/down", stamp, cdr("sensor_msgs/msg/CompressedImage",
                                             ros_compressed_image(stamp, cv2.imencode(".png", image)[1].tobytes(),
                                                                  "png"))))
    write_bag(path, {"/front": "sensor_msgs/msg/CompressedImage", "/down": "sensor_msgs/msg/CompressedImage",
                     "/pose": "geometry_msgs/msg/PoseStamped"}, messages)
    return images


def test_several_image_topics_need_a_choice(tmp_path):
    images = _two_camera_bag(tmp_path / "two.mcap")
    with pytest.raises(UserError, match=r"several image topics \(/down, /front\).*--image-topic"):
        read_session(tmp_path / "two.mcap")
    got = read_session(tmp_path / "two.mcap", image_topic="/down")
    for f, image in zip(got.frames, images):
        np.testing.assert_array_equal(f.image, image)
    with pytest.raises(UserError, match="no topic '/side'"):
        read_session(tmp_path / "two.mcap", image_topic="/side")
    with pytest.raises(UserError, match="not a supported pose type"):
        read_session(tmp_path / "two.mcap", image_topic="/down", pose_topic="/front")


def test_scale_comes_from_argument_then_metadata_then_nothing(tmp_path):
    write_session(planted_session(2), tmp_path / "s.mcap")
    assert read_session(tmp_path / "s.mcap").mm_per_px == 1.25
    assert read_session(tmp_path / "s.mcap", mm_per_px=0.5).mm_per_px == 0.5
    _two_camera_bag(tmp_path / "two.mcap")
    assert read_session(tmp_path / "two.mcap", image_topic="/down").mm_per_px is None
    with pytest.raises(UserError, match="positive"):
        read_session(tmp_path / "s.mcap", mm_per_px=-1)
    rng = np.random.default_rng(0)
    stamp = T0
    write_bag(tmp_path / "m.mcap", {"/cam": "sensor_msgs/msg/CompressedImage", "/pose": "geometry_msgs/msg/PoseStamped"},
              [("/cam", stamp, cdr("sensor_msgs/msg/CompressedImage", ros_compressed_image(stamp, jpeg(texture(rng, 8, 8))))),
               ("/pose", stamp, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(stamp, Pose(0, 0))))],
              metadata={"mm_per_px": "one point two", "role": "survey"})
    with pytest.raises(UserError, match=r"m.mcap: metadata record 'groundmap' has mm_per_px='one point two'"):
        read_session(tmp_path / "m.mcap")
    assert read_session(tmp_path / "m.mcap", mm_per_px=1.5).mm_per_px == 1.5


def test_protobuf_foxglove_files_are_refused_clearly(tmp_path):
    from mcap.writer import Writer

    with open(tmp_path / "pb.mcap", "wb") as f:
        writer = Writer(f)
        writer.start(profile="", library="test")
        for topic, name in (("/cam", "foxglove.CompressedImage"), ("/pose", "foxglove.PoseInFrame")):
            sid = writer.register_schema(name, "protobuf", b"\x00")
            cid = writer.register_channel(topic, "protobuf", sid)
            writer.add_message(cid, T0, b"\x08\x01", T0)
        writer.finish()
    with pytest.raises(UserError, match=r"pb.mcap: topic /cam: foxglove.CompressedImage in 'protobuf' encoding "
                                        r"is not supported"):
        read_session(tmp_path / "pb.mcap")


# ---------------------------------------------------------------- bad input

def test_empty_random_and_missing_files_are_user_errors(tmp_path):
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "noise.mcap").write_bytes(np.random.default_rng(0).bytes(5000))
    for name in ("empty.mcap", "noise.mcap", "missing.mcap"):
        with pytest.raises(UserError, match=name):
            read_session(tmp_path / name)
    (tmp_path / "folder").mkdir()
    with pytest.raises(UserError, match="no .mcap file"):
        read_session(tmp_path / "folder")


def test_unknown_schema_is_a_user_error_naming_the_topics(tmp_path):
    write_bag(tmp_path / "u.mcap", {"/scan": "sensor_msgs/msg/LaserScan"}, [("/scan", T0, b"\0" * 8)])
    with pytest.raises(UserError, match=r"u.mcap: no image topic.*/scan \(sensor_msgs/msg/LaserScan\)"):
        read_session(tmp_path / "u.mcap")


def test_images_without_poses(tmp_path):
    rng = np.random.default_rng(6)
    write_bag(tmp_path / "np.mcap", {"/cam": "sensor_msgs/msg/CompressedImage"},
              [("/cam", T0 + k * STEP, cdr("sensor_msgs/msg/CompressedImage",
                                          ros_compressed_image(T0 + k * STEP, jpeg(texture(rng, 24, 32)))))
               for k in range(3)])
    with pytest.raises(UserError, match="np.mcap: images on /cam but no pose topic"):
        read_session(tmp_path / "np.mcap")
    from groundmap.datasets._mcap_io import read_session as read_raw

    got = read_raw(tmp_path / "np.mcap", require_poses=False)
    assert len(got) == 3 and all(f.pose is None for f in got.frames)


def test_a_corrupt_jpeg_costs_one_frame_with_a_warning(tmp_path):
    rng = np.random.default_rng(7)
    images = [texture(rng, 24, 32) for _ in range(4)]
    messages = []
    for k, image in enumerate(images):
        stamp = T0 + k * STEP
        data = jpeg(image)
        if k == 1:
            data = data[:2] + bytes(200) + data[-2:]  # JPEG markers around garbage
        if k == 2:
            data = data[: len(data) // 2]  # cut short
        messages.append(("/cam", stamp, cdr("sensor_msgs/msg/CompressedImage", ros_compressed_image(stamp, data))))
        messages.append(("/pose", stamp, cdr("geometry_msgs/msg/PoseStamped", ros_pose_stamped(stamp, Pose(k, 0)))))
    messages.append(("/cam", T0 + 9 * STEP, b"\x00\x01\x00\x00\xff"))  # not even CDR
    write_bag(tmp_path / "j.mcap", {"/cam": "sensor_msgs/msg/CompressedImage",
                                    "/pose": "geometry_msgs/msg/PoseStamped"}, messages)
    with pytest.warns(SessionWarning, match=r"skipped 3 undecodable image message\(s\); first: /cam message 1"):
        got = read_session(tmp_path / "j.mcap")
    assert [f.index for f in got.frames] == [0, 1]
    assert [f.pose.x_m for f in got.frames] == [0, 3]


def test_load_bag_lists_every_topic(tmp_path):
    _two_camera_bag(tmp_path / "two.mcap")
    bag = load_bag(tmp_path / "two.mcap")
    assert {t: (i.kind, i.count) for t, i in bag.topics.items()} == \
        {"/front": ("image", 4), "/down": ("image", 4), "/pose": ("pose", 4)}
    assert bag.complete and not bag.damage and bag.profile == "ros2"


def test_poses_with_covariance_and_pose_arrays_decode_with_mcap_ros2(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    covariance = np.array([[4.0, 1.0, 0.5], [1.0, 9.0, 0.25], [0.5, 0.25, 2.0]]) * 1e-6
    with Ros2Writer(tmp_path / "t.mcap", role="track", mm_per_px=1.0) as writer:
        writer.add_pose_with_covariance("/cov", 5, Pose(0.5, 0.25, 1.0), covariance)
        writer.add_serialized("/hyp", ros_messages.POSE_ARRAY, 5,
                              writer.encoder.pose_array(5, [Pose(0.1, 0.2, 0.0), Pose(0.3, 0.4, 0.5)], "floor"))
    with open(tmp_path / "t.mcap", "rb") as f:
        decoded = {c.topic: (s.name, m) for s, c, _, m in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages()}
    name, cov = decoded["/cov"]
    assert name == ros_messages.POSE_WITH_COVARIANCE_STAMPED
    assert cov.pose.pose.position.x == 0.5 and cov.header.frame_id == "floor"
    full = np.array(cov.pose.covariance).reshape(6, 6)
    assert full[np.ix_((0, 1, 5), (0, 1, 5))] == pytest.approx(covariance)
    name, hyp = decoded["/hyp"]
    assert name == ros_messages.POSE_ARRAY and [p.position.y for p in hyp.poses] == [0.2, 0.4]


def test_image_chunks_are_stored_uncompressed_and_every_channel_offers_its_qos(tmp_path):
    """JPEG frames are not zstd-compressed again; each channel says its QoS as rosbag2 does."""
    from mcap.reader import make_reader
    from rosbags.rosbag2.metadata import parse_qos

    out = write_session(planted_session(6), tmp_path / "s.mcap")
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {""}
    for channel in summary.channels.values():
        (qos,) = parse_qos(channel.metadata["offered_qos_profiles"])
        assert qos.durability.name == "VOLATILE" and qos.reliability.name == "RELIABLE"


def test_static_transforms_are_a_latched_tf_message_of_a_camera_looking_down(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2.metadata import parse_qos

    from groundmap.datasets._frames import Mount, mount_transforms

    with Ros2Writer(tmp_path / "t.mcap", role="track", mm_per_px=1.25) as writer:
        writer.add_static_transforms(T0, mount_transforms(Mount((0.12, 0.0, 0.33))))
    with AnyReader([tmp_path / "t.mcap"]) as reader:
        (connection,) = [c for c in reader.connections if c.topic == "/tf_static"]
        assert connection.msgtype == ros_messages.TF_MESSAGE
        (_, _, raw), = list(reader.messages([connection]))
        msg = reader.deserialize(raw, connection.msgtype)
    chain = [(t.header.frame_id, t.child_frame_id) for t in msg.transforms]
    assert chain == [("base_link", "camera_optical_frame")]
    camera = msg.transforms[0].transform
    assert camera.translation.x == pytest.approx(0.12)
    q = camera.rotation
    optical_z = 1 - 2 * (q.x * q.x + q.y * q.y)      # the camera's view axis in base_link: straight down
    assert camera.translation.z == pytest.approx(0.33) and optical_z == pytest.approx(-1.0)
    with open(tmp_path / "t.mcap", "rb") as f:
        from mcap.reader import make_reader

        channels = make_reader(f).get_summary().channels.values()
    (qos,) = parse_qos(next(c for c in channels if c.topic == "/tf_static").metadata["offered_qos_profiles"])
    assert qos.durability.name == "TRANSIENT_LOCAL"
