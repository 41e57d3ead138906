"""groundmap track: follow planted paths, fall back after planted jumps, write readable MCAP."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos

from groundmap import methods
from groundmap.cli._main import main
from groundmap.datasets import write_session
from groundmap.datasets._mcap_io import load_bag, read_session
from groundmap.datasets._message_decoding import decoder_for
from groundmap.datasets._session import Session, quaternion_to_yaw
from groundmap.errors import UserError
from groundmap.methods.tracking._bank import MIN_SUPPORT
from groundmap.methods.tracking._pool import GlobalSearches
from groundmap.methods.tracking._run import run_track
from groundmap.methods.tracking._tracker import GLOBAL, MOTION_MEMORY, TRACK, WIDE, Tracker
from groundmap.methods.tracking._writer import ANNOTATIONS_TOPIC, MAP_TOPIC, POSE_PX_TOPIC, POSE_TOPIC, TrackWriter
from support.mcap import STEP, T0, PlantedFloor


@pytest.fixture(scope="module")
def floor():
    return PlantedFloor(seed=3)


@pytest.fixture(scope="module")
def method():
    """The thesis's best method: the tracker's mechanics do not depend on which method it drives."""
    return methods.get("i20_ratio")


@pytest.fixture(scope="module")
def gmap(floor, method):
    return method.build_map(floor.survey)


def slow_path(n: int = 20):
    """Centres (texture px) moving 3 px right and 2 px down per frame."""
    return [(100.5 + 3 * k, 82.5 + 2 * k) for k in range(n)]


def errors_px(floor, gmap, summary, centres):
    truth = np.array([floor.to_map(gmap, c) for c in centres])
    found = np.array([(s.estimate.x_px, s.estimate.y_px) for s in summary.steps])
    return np.hypot(*(found - truth).T)


def test_tracking_a_planted_path_recovers_every_position(floor, method, gmap):
    centres = slow_path()
    summary = run_track(floor.path(centres), Tracker(method, gmap, radius_px=24), progress=False)
    assert summary.frames == len(centres) and summary.located == len(centres)
    assert errors_px(floor, gmap, summary, centres).max() < 1.0
    assert [s.mode for s in summary.steps] == [GLOBAL] + [TRACK] * (len(centres) - 1)
    assert summary.fallbacks == 0 and summary.global_searches == 1
    assert summary.median_error_mm < floor.MM_PER_PX   # floor poses through the map's floor transform
    # The window follows the motion: the largest one until a velocity has been checked, then the
    # smallest, since the constant-velocity prediction of this path is right to a pixel.
    radii = [s.radius_px for s in summary.steps]
    assert radii[:3] == [None, 24.0, 24.0]
    assert all(r == Tracker.radius_for(0.0) for r in radii[4:])


def test_a_planted_jump_is_caught_by_the_wide_window(floor, method, gmap):
    before = slow_path(20)
    jump = len(before)
    after = [(205.5 - 3 * k, 185.5 - 2 * k) for k in range(12)]   # 48 px right, 65 px down of the last
    centres = before + after
    summary = run_track(floor.path(centres), Tracker(method, gmap, radius_px=24), progress=False)
    assert errors_px(floor, gmap, summary, centres).max() < 1.0
    modes = [s.mode for s in summary.steps]
    # The jump's frame misses its small window and is found in the wide one. The next frames,
    # predicted with a velocity the jump spoiled, leave the motion too erratic for a tracking
    # window until the jump's error has left the tracker's memory; then the path is tracked again.
    assert modes[jump] == WIDE and summary.steps[jump].fallback
    assert [k for k, s in enumerate(summary.steps) if s.fallback] == [jump]
    assert set(modes[jump + 1:jump + 1 + MOTION_MEMORY]) == {GLOBAL}
    assert set(modes[jump + 2 + MOTION_MEMORY:]) == {TRACK}


def test_a_jump_beyond_the_wide_window_falls_back_to_a_global_search(floor, method, gmap):
    centres = slow_path(20) + [(205.5 - 3 * k, 185.5 - 2 * k) for k in range(3)]
    tracker = Tracker(method, gmap, radius_px=24, wide_radius_px=40)   # the jump is 65 px
    summary = run_track(floor.path(centres), tracker, progress=False)
    assert errors_px(floor, gmap, summary, centres).max() < 1.0
    assert summary.steps[20].mode == GLOBAL and summary.steps[20].fallback
    assert summary.widened == 0


def test_prediction_keeps_a_fast_path_tracked(floor, method, gmap):
    centres = [(100.5 + 26 * k, 82.5 + 18 * k) for k in range(5)]   # 26 px a frame: beyond a 24 px window
    predicted = run_track(floor.path(centres), Tracker(method, gmap, radius_px=24), progress=False)
    still = run_track(floor.path(centres), Tracker(method, gmap, radius_px=24, predict=False), progress=False)
    assert [s.fallback for s in predicted.steps] == [False, True, False, False, False]
    assert [s.mode for s in predicted.steps] == [GLOBAL, WIDE, TRACK, TRACK, TRACK]
    # Without prediction every frame is 26 px from the last: more than a tracking window holds.
    assert [s.mode for s in still.steps] == [GLOBAL, WIDE, GLOBAL, GLOBAL, GLOBAL]
    assert errors_px(floor, gmap, predicted, centres).max() < 1.0
    assert errors_px(floor, gmap, still, centres).max() < 1.0


def test_a_frame_off_the_map_is_not_trusted_in_its_window(floor, method, gmap):
    tracker = Tracker(method, gmap, radius_px=24)
    centres = slow_path(3)
    frames = floor.path(centres)
    flat = frames[-1].image * 0 + 128   # no texture: nothing to match
    frames.append(type(frames[-1])(len(frames), frames[-1].stamp_ns + STEP, flat, None))
    summary = run_track(frames, tracker, progress=False)
    assert not summary.steps[-1].estimate.located and summary.steps[-1].fallback
    assert summary.located == 3


def test_only_erratic_motion_is_expected_in_the_whole_map(method, gmap):
    tracker = Tracker(method, gmap, radius_px=24)
    assert not tracker.expects_global(0)                 # no motion seen yet: a window is tried
    tracker._errors.extend([1.0, 2.0, 30.0])             # one error asks for a 64 px window
    assert tracker.expects_global(0) and tracker.expects_global(1)
    assert tracker.expects_global(MOTION_MEMORY - 1)     # the 30 px error is still remembered then
    tracker._errors.extend([1.0, 1.0, 1.0])              # it is the oldest of the last four now
    assert tracker.expects_global(0) and not tracker.expects_global(1)


def test_search_workers_give_the_same_steps_as_one_process(tmp_path, floor, method, gmap):
    rng = np.random.default_rng(5)
    jumps = [(rng.uniform(*floor.x_range), rng.uniform(*floor.y_range)) for _ in range(12)]
    centres = slow_path(6) + jumps + slow_path(6)
    alone = run_track(floor.path(centres), Tracker(method, gmap, radius_px=24), progress=False)
    gmap.save(tmp_path / "floor.gmap")   # the workers read the map file, as in `groundmap track`
    with GlobalSearches(method, gmap, 2, map_path=tmp_path / "floor.gmap") as searches:
        searches.wait_started()
        ahead = run_track(floor.path(centres), Tracker(method, gmap, radius_px=24), progress=False,
                          searches=searches)
    def same(step):
        return step.estimate, step.mode, step.fallback, step.prior, step.radius_px

    assert [same(s) for s in ahead.steps] == [same(s) for s in alone.steps]
    assert searches.submitted >= 6 and alone.global_searches >= searches.submitted
    assert errors_px(floor, gmap, ahead, centres).max() < 1.0


def read_back(path):
    """Messages of every topic as ``{topic: [(stamp_ns, message), ...]}`` via rosbags' AnyReader."""
    out = {}
    with AnyReader([path]) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            stamp = getattr(msg, "header", None)
            ns = stamp.stamp.sec * 1_000_000_000 + stamp.stamp.nanosec if stamp else None
            out.setdefault(connection.topic, []).append((ns, msg, connection.msgtype))
    return out


def test_the_track_file_reads_back_with_rosbags_and_with_groundmap(tmp_path, floor, method, gmap):
    centres = slow_path(12)
    frames = floor.path(centres)
    path = tmp_path / "track.mcap"
    with TrackWriter(path, gmap, meta={"source": "planted"}) as writer:
        summary = run_track(frames, Tracker(method, gmap, radius_px=24), writer=writer, progress=False)
    assert writer.poses_written == len(frames)

    topics = read_back(path)
    stamps = [f.stamp_ns for f in frames]
    assert [ns for ns, _, _ in topics[POSE_TOPIC]] == stamps
    assert [ns for ns, _, _ in topics[POSE_PX_TOPIC]] == stamps
    assert len(topics[MAP_TOPIC]) == 1 and topics[MAP_TOPIC][0][0] == stamps[0]
    assert len(topics[ANNOTATIONS_TOPIC]) == len(frames)
    assert {t for _, _, t in topics[ANNOTATIONS_TOPIC]} == {"foxglove_msgs/msg/ImageAnnotations"}
    for (_, msg, _), frame, step in zip(topics[POSE_TOPIC], frames, summary.steps):
        # base_link in REP 105's map (z up): the image floor's (x, -y); image columns along +x = heading 90°
        assert msg.header.frame_id == "map"
        p = msg.pose.position
        assert math.hypot(p.x - frame.pose.x_m, p.y + frame.pose.y_m) * 1000 < floor.MM_PER_PX
        q = msg.pose.orientation
        assert abs(quaternion_to_yaw(q.x, q.y, q.z, q.w) - math.pi / 2) < 0.01
    for (_, msg, _), step in zip(topics[POSE_PX_TOPIC], summary.steps):
        assert msg.header.frame_id == "map_px"        # pixels, not REP 105's metric map frame
        assert (msg.pose.position.x, msg.pose.position.y) == pytest.approx(
            (step.estimate.x_px, step.estimate.y_px))
    (_, tf, _), = topics["/tf_static"]
    assert [(t.header.frame_id, t.child_frame_id) for t in tf.transforms] == [("base_link", "camera_optical_frame")]
    assert {msg.transforms[0].child_frame_id for _, msg, _ in topics["/tf"]} == {"base_link"}   # no odometry
    assert topics[MAP_TOPIC][0][1].header.frame_id == "map_px"
    with open(path, "rb") as f:
        channels = {c.topic: c for c in make_reader(f).get_summary().channels.values()}
    for topic, durability in ((MAP_TOPIC, "TRANSIENT_LOCAL"), ("/tf_static", "TRANSIENT_LOCAL"),
                              (POSE_TOPIC, "VOLATILE")):
        (qos,) = parse_qos(channels[topic].metadata["offered_qos_profiles"])
        assert qos.durability.name == durability, topic
    drawing = topics[ANNOTATIONS_TOPIC][-1][1]
    assert len(drawing.points[0].points) == len(frames)           # the trail
    assert drawing.circles[0].position.x == pytest.approx(summary.steps[-1].estimate.x_px + 0.5)

    # groundmap's own reader: topics by kind, the map as the one image (PNG: exact), poses by stamp.
    bag = load_bag(path)
    assert bag.complete and bag.topics[POSE_TOPIC].count == len(frames)
    assert bag.topics[MAP_TOPIC].kind == "image"
    info = bag.topics[POSE_TOPIC]
    decode = decoder_for(info.schema_name, info.message_encoding)
    decoded = [decode(m.data) for m in bag.messages if m.topic == POSE_TOPIC]
    assert [d.stamp_ns for d in decoded] == stamps
    session = read_session(path, pose_topic=POSE_TOPIC)
    assert session.role == "track" and session.mm_per_px == gmap.mm_per_px
    assert session.frames[0].pose.x_m == pytest.approx(frames[0].pose.x_m, abs=floor.MM_PER_PX / 1000)
    assert session.meta["method"] == gmap.method and session.meta["source"] == "planted"
    assert np.array_equal(session.frames[0].image, gmap.gray)


def test_ctrl_c_ends_the_run_and_finishes_the_file(tmp_path, floor, method, gmap):
    frames = floor.path(slow_path(10))

    def interrupted():
        yield from frames[:4]
        raise KeyboardInterrupt

    path = tmp_path / "cut.mcap"
    with TrackWriter(path, gmap) as writer:
        summary = run_track(interrupted(), Tracker(method, gmap), writer=writer, progress=False)
    assert summary.stopped_by == "interrupt" and summary.frames == 4
    assert len(read_back(path)[POSE_TOPIC]) == 4


def test_a_map_without_floor_poses_is_refused_before_writing(tmp_path, gmap):
    blind = type(gmap)(**{**gmap.__dict__, "frame_poses": gmap.frame_poses * np.nan, "cache": {}})
    with pytest.raises(UserError, match="fewer than two survey frames have poses"):
        TrackWriter(tmp_path / "x.mcap", blind)
    assert not (tmp_path / "x.mcap").exists()


@pytest.fixture(scope="module")
def on_disk(tmp_path_factory, floor, gmap):
    folder = tmp_path_factory.mktemp("track-cli")
    gmap.save(folder / "floor.gmap")
    centres = slow_path(15)
    write_session(Session(floor.path(centres), floor.MM_PER_PX, "queries", {}), folder / "path.mcap",
                  image_format="png")
    return folder


def test_track_command_follows_a_session(on_disk, capsys):
    out = on_disk / "out.mcap"
    status = main(["track", "--map", str(on_disk / "floor.gmap"), str(on_disk / "path.mcap"), "--out", str(out),
                   "--tracker", "window", "--radius-px", "24", "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert report["frames"] == report["poses_written"] == 15 and report["fallbacks"] == 0
    assert report["median_error_mm"] < PlantedFloor.MM_PER_PX and report["poses_with_truth"] == 15
    assert [ns for ns, _, _ in read_back(out)[POSE_TOPIC]] == [T0 + k * STEP for k in range(15)]
    # With search workers, which read the map file themselves: the same poses.
    ahead = on_disk / "ahead.mcap"
    assert main(["track", "--map", str(on_disk / "floor.gmap"), str(on_disk / "path.mcap"), "--out", str(ahead),
                 "--tracker", "window", "--radius-px", "24", "--workers", "2", "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["search_workers"] == 2

    def poses(path):
        return [(ns, m.pose.position.x, m.pose.position.y) for ns, m, _ in read_back(path)[POSE_TOPIC]]

    assert poses(ahead) == poses(out)
    # Plain text, and the refusals.
    assert main(["track", "--map", str(on_disk / "floor.gmap"), str(on_disk / "path.mcap"), "--out", str(out),
                 "--force", "--quiet"]) == 0
    assert "15 frames in" in capsys.readouterr().out
    assert main(["track", "--map", str(on_disk / "floor.gmap"), str(on_disk / "path.mcap"), "--out", str(out),
                 "--quiet"]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    other = next(n for n in methods.available() if n != "i20_ratio")
    assert main(["track", "--map", str(on_disk / "floor.gmap"), "--method", other, str(on_disk / "path.mcap"),
                 "--out", str(on_disk / "o2.mcap"), "--quiet"]) == 2
    assert "was built by 'i20_ratio'" in capsys.readouterr().err
    assert not (on_disk / "o2.mcap").exists()


def test_track_command_follows_a_camera(on_disk, floor, capsys):
    # An image sequence opened as a camera (OpenCV's CAP_IMAGES) stands in for a live device.
    shots = on_disk / "shots"
    shots.mkdir()
    for k, c in enumerate(slow_path(6)):
        cv2.imwrite(str(shots / f"frame_{k:04d}.png"), floor.cut(c))
    out = on_disk / "camera.mcap"
    status = main(["track", "--map", str(on_disk / "floor.gmap"), f"camera:{shots}/frame_%04d.png",
                   "--camera-api", "images", "--out", str(out), "--radius-px", "24", "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out)
    # the hypothesis tracker vouches for a pose from the frame its place has been confirmed in a row
    assert status == 0 and report["frames"] == 6 and report["located"] == 6 - (MIN_SUPPORT - 1)
    assert report["median_error_mm"] is None          # a camera gives no truth
    stamps = [ns for ns, _, _ in read_back(out)[POSE_TOPIC]]
    assert len(stamps) == report["located"] and stamps == sorted(set(stamps))


def test_track_command_refuses_bad_options(on_disk, capsys):
    base = ["track", "--map", str(on_disk / "floor.gmap"), str(on_disk / "path.mcap"), "--out",
            str(on_disk / "bad.mcap"), "--tracker", "window", "--quiet"]
    assert main(base + ["--radius-px", "1"]) == 2
    assert "--radius-px 1.0: need a search radius" in capsys.readouterr().err
    assert main(base + ["--wide-radius-px", "20"]) == 2
    assert "--wide-radius-px 20.0: need 0 (no wide window) or more than --radius-px (48)" in capsys.readouterr().err
    assert main(["track", "--map", str(on_disk / "floor.gmap"), "camera:", "--out", str(on_disk / "c.mcap")]) == 2
    assert "needs a device" in capsys.readouterr().err
    assert main(["track", "--map", str(on_disk / "floor.gmap"), "camera:0", "--workers", "2", "--out",
                 str(on_disk / "c.mcap")]) == 2
    assert "--workers 2: a live camera is tracked frame by frame" in capsys.readouterr().err
    assert main(base + ["--min-confidence", "2"]) == 2
    assert not (on_disk / "bad.mcap").exists()
