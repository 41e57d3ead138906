"""groundmap track with odometry: TUM and MCAP outputs read back, and the live view served to a real client."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from groundmap.cli._main import main
from groundmap.datasets import _ros_messages as ros_messages
from groundmap.datasets._mcap_io import ODOMETRY_TOPIC, SessionWriter
from groundmap.datasets._message_decoding import typestore
from groundmap.datasets._tum import read_tum
from groundmap.methods.tracking._bank import MIN_SUPPORT
from groundmap.methods.tracking._writer import HYPOTHESES_TOPIC, MAP_TOPIC, POSE_COV_TOPIC, POSE_TOPIC
from support.foxglove import FoxgloveClient, foxglove_client
from support.mcap import PlantedFloor
from support.processes import interruptible
from support.tracking import drifting_odometry, drive  # noqa: F401  (drive: the recorded drive fixture)


def read_back(path: Path) -> dict[str, list]:
    with AnyReader([path]) as reader:
        out: dict[str, list] = {}
        for connection, stamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((stamp, reader.deserialize(raw, connection.msgtype)))
    return out


def test_track_fuses_the_sessions_odometry_and_writes_tum_and_covariances(drive, capsys):
    folder, frames = drive
    out, tum = folder / "track.mcap", folder / "track.tum"
    status = main(["track", "--map", str(folder / "floor.gmap"), str(folder / "drive.mcap"), "--out", str(out),
                   "--tum", str(tum), "--json", "--quiet"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0 and report["odometry"] and report["tracker"] == "hypotheses"
    # Only confident poses are reported: from the frame the place has been confirmed MIN_SUPPORT times.
    vouched = frames[MIN_SUPPORT - 1:]
    assert report["frames"] == len(frames) and report["located"] == len(vouched) and report["lost"] == 0
    assert report["median_error_mm"] < PlantedFloor.MM_PER_PX and report["poses_with_truth"] == len(vouched)
    messages = read_back(out)
    poses = [(stamp, m.pose.position.x, m.pose.position.y) for stamp, m in messages[POSE_TOPIC]]
    # The TUM file holds the same poses, to the nanosecond and the micrometre.
    trajectory = read_tum(tum)
    assert [s for s, _ in trajectory] == [s for s, _, _ in poses] == [f.stamp_ns for f in vouched]
    assert np.allclose([(p.x_m, p.y_m) for _, p in trajectory], [(x, y) for _, x, y in poses], atol=1e-6)
    # Beside each pose, its covariance (floor metres: a pixel, 2.5 mm, for the global search's answer,
    # a fraction of one once matches have been fused) and the hypotheses.
    covariances = messages[POSE_COV_TOPIC]
    assert [s for s, _ in covariances] == [s for s, _, _ in poses]
    for _, m in covariances:
        assert m.header.frame_id == "map"
        assert 0 < np.sqrt(m.pose.covariance.reshape(6, 6)[0, 0]) < PlantedFloor.MM_PER_PX / 1000
    # the hypotheses are listed every frame, vouched for or not
    assert [s for s, _ in messages[HYPOTHESES_TOPIC]] == [f.stamp_ns for f in frames]
    assert all(len(m.poses) == 1 for _, m in messages[HYPOTHESES_TOPIC])
    assert main(["track", "--map", str(folder / "floor.gmap"), str(folder / "drive.mcap"), "--out",
                 str(folder / "other.mcap"), "--tum", str(tum), "--quiet"]) == 2
    assert f"{tum}: exists; pass --force" in capsys.readouterr().err
    # groundmap info reads the output: its floor poses are the pose topic its metadata names
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["role"] == "track" and info["pose_topic"] == POSE_TOPIC
    assert {t["topic"]: t["count"] for t in info["topics"]}[POSE_TOPIC] == len(vouched)
    assert info["poses"] == len(vouched) and "frames" not in info          # poses over time, not the map picture
    assert info["seconds"] == (vouched[-1].stamp_ns - vouched[0].stamp_ns) / 1e9
    xs = [x for _, x, _ in poses]
    assert (info["pose_extent"]["x_min_m"], info["pose_extent"]["x_max_m"]) == (min(xs), max(xs))
    assert main(["info", str(out)]) == 0
    assert f"track:   {len(vouched)} poses on {POSE_TOPIC} over" in capsys.readouterr().out


def test_live_view_serves_the_pose_to_a_websocket_client(drive):
    folder, frames = drive
    out = folder / "live.mcap"
    command = [sys.executable, "-m", "groundmap.cli._main", "track", "--map", str(folder / "floor.gmap"),
               str(folder / "drive.mcap"), "--out", str(out), "--force", "--quiet", "--live-view", "--port", "0",
               "--playback-speed", "0"]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                               preexec_fn=interruptible)
    try:
        url, ended = None, False
        for line in process.stderr:   # the address first, then the end of the (unpaced) session
            url = url or (m.group(0) if (m := re.search(r"ws://[\d.]+:\d+", line)) else None)
            if "the session has ended" in line:
                ended = True
                break
        assert url and ended
        with foxglove_client(url) as ws:
            client = FoxgloveClient(ws)
            client.wait_for_topics(POSE_COV_TOPIC, POSE_TOPIC)
            assert client.channels[POSE_COV_TOPIC]["schemaName"] == ros_messages.POSE_WITH_COVARIANCE_STAMPED
            client.subscribe(POSE_COV_TOPIC, 1)
            clock = client.next_time()   # the clock, to a viewer that comes after the drive
            stamp, payload = client.next_message(1)   # the last pose, served to a viewer that comes late
            # Ctrl-C while the viewer is still connected: the server stops and the run ends
            process.send_signal(signal.SIGINT)
            stdout, stderr = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert "Callback failed" not in stderr and "Traceback" not in stderr
    assert process.returncode == 0 and f"{len(frames)} frames in" in stdout
    message = typestore().deserialize_cdr(payload, ros_messages.POSE_WITH_COVARIANCE_STAMPED)
    assert stamp == clock == frames[-1].stamp_ns
    assert message.pose.pose.position.x == pytest.approx(frames[-1].pose.x_m, abs=PlantedFloor.MM_PER_PX / 1000)
    assert read_back(out)[POSE_COV_TOPIC][-1][0] == stamp   # the file got what the viewer saw


def test_a_tum_file_that_cannot_be_written_is_refused_before_tracking(drive, capsys):
    folder, _ = drive
    base = ["track", "--map", str(folder / "floor.gmap"), str(folder / "drive.mcap"), "--quiet"]
    out = folder / "refused.mcap"
    assert main(base + ["--out", str(out), "--tum", str(out), "--force"]) == 2
    assert f"--tum {out}: is --out too" in capsys.readouterr().err
    assert main(base + ["--out", str(out), "--tum", str(folder / "drive.mcap" / "t.tum")]) == 2
    assert "t.tum: cannot write here (a folder on its path is a file)" in capsys.readouterr().err
    assert not out.exists()


def test_ctrl_c_at_the_start_leaves_a_finished_file_or_none(drive, monkeypatch, capsys):
    from mcap.reader import make_reader

    from groundmap.datasets._mcap_io import load_bag
    from groundmap.methods.tracking import _bank as bank
    from groundmap.methods.tracking import _writer as writer

    folder, _ = drive
    base = ["track", "--map", str(folder / "floor.gmap"), str(folder / "drive.mcap"), "--quiet", "--force"]

    def interrupted(*_args, **_kw):
        raise KeyboardInterrupt

    # while the map is encoded: no file is begun
    with monkeypatch.context() as m:
        m.setattr(writer, "map_png", interrupted)
        assert main(base + ["--out", str(folder / "early.mcap")]) == 130
    assert not (folder / "early.mcap").exists()
    # on the first frame: the file is finished (footer, summary) and shows the map
    with monkeypatch.context() as m:
        m.setattr(bank.HypothesisTracker, "step", interrupted)
        assert main(base + ["--out", str(folder / "first.mcap")]) == 130   # Ctrl-C: exit 130, the file whole
    assert "stopped by Ctrl-C" in capsys.readouterr().out
    with open(folder / "first.mcap", "rb") as f:
        assert make_reader(f).get_summary() is not None   # the summary the footer points to
    assert MAP_TOPIC in load_bag(folder / "first.mcap").topics


def test_a_simulated_drive_cut_short_is_tracked_without_its_truth_and_one_warning(drive, tmp_path, capsys):
    folder, frames = drive
    whole, cut = tmp_path / "whole.mcap", tmp_path / "cut.mcap"
    truth = [[f.pose.x_m, f.pose.y_m, f.pose.yaw] for f in frames]
    with SessionWriter(whole, role="queries", mm_per_px=PlantedFloor.MM_PER_PX, image_format="png",
                       meta={"true_poses": truth}) as writer:
        for frame, (stamp, pose) in zip(frames, drifting_odometry([f.pose for f in frames])):
            writer.add_odometry(ODOMETRY_TOPIC, stamp, pose)
            writer.add(frame)
    cut.write_bytes(whole.read_bytes()[:int(whole.stat().st_size * 0.6)])   # a recording killed part-way
    assert main(["track", "--map", str(folder / "floor.gmap"), str(cut), "--out", str(tmp_path / "t.mcap"),
                 "--json", "--quiet"]) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)
    assert 0 < report["frames"] < len(frames) and report["median_error_mm"] is None
    warned = [line for line in captured.err.splitlines() if "tracking it without the true poses" in line]
    assert len(warned) == 1 and "groundmap recover" in warned[0] and "true_poses" not in warned[0]
