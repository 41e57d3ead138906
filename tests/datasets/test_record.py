"""``groundmap record``: sources, triggers, plans, Ctrl-C and SIGKILL."""

from __future__ import annotations

import io
import math
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, UserError, read_session
from groundmap.datasets._mcap_io import SessionWarning
from groundmap.datasets._plan import grid_plan
from groundmap.datasets._recorder import Trigger, record
from groundmap.datasets._sources import CameraSource, Capture, FrameSource, ImageFolderSource
from support.mcap import texture
from support.paths import REPO


@pytest.fixture
def shots(tmp_path) -> tuple[Path, list[np.ndarray]]:
    """Eight distinct PNG images named so that natural order differs from text order (2 < 10)."""
    rng = np.random.default_rng(11)
    folder = tmp_path / "shots"
    folder.mkdir()
    images = [texture(rng, 24, 32) for _ in range(8)]
    for k, image in enumerate(images):
        cv2.imwrite(str(folder / f"shot_{k * 4}.png"), image)  # shot_0, shot_4, shot_8, shot_12, ...
    return folder, images


def _read_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return read_session(path)


def test_pictures_without_poses_are_a_free_path_without_poses_and_refused_as_queries(tmp_path, shots, capsys):
    """No grid is guessed for pictures without poses; as queries they could not be scored, so they are refused."""
    from groundmap.datasets._mcap_io import load_bag, session_from_bag

    folder, _ = shots
    out = tmp_path / "s.mcap"
    assert main(["record", "images", str(folder), "--out", str(out), "--mm-per-px", "1.25", "--quiet"]) == 0
    assert "wrote 8/8 frames" in capsys.readouterr().err
    session, _ = session_from_bag(load_bag(out), require_poses=False)
    assert len(session) == 8 and all(f.pose is None for f in session.frames)
    assert session.meta["path"] == "free" and "plan" not in session.meta
    assert main(["record", "images", str(folder), "--out", str(tmp_path / "q.mcap"), "--mm-per-px", "1.25",
                 "--role", "queries"]) == 2
    assert "no true pose to score a query against" in capsys.readouterr().err
    assert main(["record", "images", str(folder), "--out", str(tmp_path / "g.mcap"), "--mm-per-px", "1.25",
                 "--columns", "2", "--stops", "3", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "6/6 frames" in err and "2 of the 8 pictures left out" in err


def test_images_with_a_pose_csv(tmp_path, shots):
    folder, images = shots
    csv = tmp_path / "poses.csv"
    rows = ["file,x_m,y_m,yaw"] + [f"shot_{k * 4}.png,{0.1 * k},{-0.05 * k},{0.01 * k}" for k in range(8)]
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "s.mcap"
    assert main(["record", "images", str(folder), "--poses", str(csv), "--out", str(out),
                 "--format", "png", "--role", "queries", "--mm-per-px", "2", "--quiet"]) == 0
    got = _read_quietly(out)
    assert len(got) == 8 and got.role == "queries" and got.mm_per_px == 2.0
    assert got.meta["path"] == "free" and "plan" not in got.meta   # posed images are a free path
    assert grid_plan(got) is None
    for k, frame in enumerate(got.frames):
        np.testing.assert_array_equal(frame.image, images[k])
        assert (frame.pose.x_m, frame.pose.y_m) == pytest.approx((0.1 * k, -0.05 * k))
        assert frame.pose.yaw == pytest.approx(0.01 * k)


def test_posed_images_are_a_grid_only_when_told(tmp_path, shots):
    """``--grid 2x4``: the poses' steps and origin make the plan; a free path otherwise (above)."""
    folder, _ = shots
    csv = tmp_path / "poses.csv"
    rows = ["file,x_m,y_m"] + [f"shot_{4 * k}.png,{0.3 * (k // 4) + 0.5},{0.1 * (k % 4)}" for k in range(8)]
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "g.mcap"
    assert main(["record", "images", str(folder), "--poses", str(csv), "--grid", "2x4",
                 "--mm-per-px", "1.25", "--out", str(out), "--quiet"]) == 0
    plan = grid_plan(_read_quietly(out))
    assert (plan.columns, plan.stops) == (2, 4)
    assert (plan.column_step_mm, plan.stop_step_mm, plan.origin_x_m) == pytest.approx((300, 100, 0.5))


def test_images_take_the_plan_poses_and_stop_when_the_plan_is_done(tmp_path, shots):
    folder, images = shots
    out = tmp_path / "s.mcap"
    assert main(["record", "images", str(folder / "*.png"), "--out", str(out), "--columns", "2",
                 "--stops", "3", "--column-step-mm", "300", "--stop-step-mm", "100", "--format", "png",
                 "--mm-per-px", "1.25", "--quiet"]) == 0
    got = _read_quietly(out)
    plan = SurveyPlan(2, 3, 300, 100)
    assert got.meta["plan"] == plan.to_dict()
    assert [(f.pose.x_m, f.pose.y_m) for f in got.frames] == \
        [(plan.nominal_pose(k).x_m, plan.nominal_pose(k).y_m) for k in range(6)]
    np.testing.assert_array_equal(got.frames[5].image, images[5])


def test_interval_trigger_keeps_every_nth_image(tmp_path, shots):
    folder, images = shots
    out = tmp_path / "s.mcap"
    assert main(["record", "images", str(folder), "--out", str(out), "--trigger", "interval", "--columns", "1",
                 "--stops", "8", "--every", "3", "--format", "png", "--mm-per-px", "1.25", "--quiet"]) == 0
    got = _read_quietly(out)
    assert len(got) == 3  # images 0, 3, 6 (one second apart)
    for frame, k in zip(got.frames, (0, 3, 6)):
        np.testing.assert_array_equal(frame.image, images[k])


def test_camera_path_with_an_image_sequence_as_the_device(tmp_path, shots, capsys):
    folder, images = shots
    for k, image in enumerate(images):
        cv2.imwrite(str(tmp_path / f"cam_{k:04d}.png"), image)
    out = tmp_path / "cam.mcap"
    assert main(["record", "camera", str(tmp_path / "cam_%04d.png"), "--api", "images", "--trigger",
                 "every-frame", "--frames", "5", "--format", "png", "--quiet", "--mm-per-px", "1.25", "--out", str(out)]) == 0
    assert "camera" in capsys.readouterr().err
    got = _read_quietly(out)
    assert len(got) == 5
    for frame, image in zip(got.frames, images):
        np.testing.assert_array_equal(frame.image, image)
    assert [f.stamp_ns for f in got.frames] == sorted({f.stamp_ns for f in got.frames})
    assert got.meta["source"].startswith("camera")


def test_enter_trigger_takes_one_frame_per_line_and_stops_at_end_of_input(tmp_path, shots):
    folder, images = shots
    prompts = io.StringIO()
    with ImageFolderSource(str(folder)) as source:
        result = record(source, tmp_path / "s.mcap", plan=SurveyPlan(2, 3), trigger=Trigger("enter"), mm_per_px=1.25,
                        image_format="png", stdin=io.StringIO("\n\n\n"), stderr=prompts, progress=False)
    assert (result.frames, result.planned, result.stopped_by) == (3, 6, "input")
    assert "column 1/2, stop 3/3" in prompts.getvalue()
    assert "column 2/2, stop 1/3" in prompts.getvalue()
    assert len(_read_quietly(tmp_path / "s.mcap")) == 3


class _InterruptedSource(FrameSource):
    """Gives three frames, then Ctrl-C."""

    description = "interrupted"

    def __init__(self):
        self.k = 0

    def next_frame(self, fresh=False):
        self.k += 1
        if self.k > 3:
            raise KeyboardInterrupt
        return Capture(np.full((8, 8), self.k * 10, np.uint8), self.k * 1_000_000_000)


def test_ctrl_c_finishes_the_file_and_keeps_the_frames(tmp_path):
    result = record(_InterruptedSource(), tmp_path / "s.mcap", plan=SurveyPlan(), trigger=Trigger("every-frame"),
                    image_format="png", progress=False, mm_per_px=1.25)
    assert result.stopped_by == "interrupt" and result.frames == 3
    got = _read_quietly(tmp_path / "s.mcap")  # finished: no warning
    assert [int(f.image[0, 0]) for f in got.frames] == [10, 20, 30]


def test_a_missing_camera_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["record", "camera", "57", "--mm-per-px", "1.25", "--out", str(tmp_path / "c.mcap")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("groundmap: error: camera 57: cannot open")
    assert not (tmp_path / "c.mcap").exists()
    with pytest.raises(UserError, match="camera .*nothing_%04d.png"):
        CameraSource(str(tmp_path / "nothing_%04d.png"), api="images")


def test_record_refuses_to_overwrite_and_names_bad_inputs(tmp_path, shots, capsys):
    folder, _ = shots
    out = tmp_path / "s.mcap"
    out.write_bytes(b"an hour of survey")
    assert main(["record", "images", str(folder), "--mm-per-px", "1.25", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err and out.read_bytes() == b"an hour of survey"
    csv = tmp_path / "p.csv"
    csv.write_text("file,x_m,y_m\nshot_0.png,0,0\n")
    assert main(["record", "images", str(folder), "--poses", str(csv), "--mm-per-px", "1",
                 "--out", str(tmp_path / "t.mcap")]) == 2
    assert "p.csv: no pose for 7 image(s)" in capsys.readouterr().err
    assert main(["record", "images", str(tmp_path / "none*.png"), "--mm-per-px", "1",
                 "--out", str(tmp_path / "t.mcap")]) == 2
    assert "no image files" in capsys.readouterr().err


def test_video_file(tmp_path):
    path = tmp_path / "v.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (64, 48))
    for k in range(6):
        writer.write(np.full((48, 64, 3), 40 * k, np.uint8))
    writer.release()
    out = tmp_path / "v.mcap"
    assert main(["record", "video", str(path), "--frames", "4", "--mm-per-px", "1.25", "--out", str(out),
                 "--quiet"]) == 0
    got = _read_quietly(out)
    assert len(got) == 4
    assert [round(float(f.image.mean()) / 40) for f in got.frames] == [0, 1, 2, 3]
    assert got.frames[1].stamp_ns - got.frames[0].stamp_ns == 100_000_000  # 10 fps


def test_sigkilled_recording_keeps_its_flushed_frames(tmp_path, shots):
    """A recorder waiting for Enter after 3 frames is killed: the 3 frames read back, with a warning."""
    folder, images = shots
    for k, image in enumerate(images):
        cv2.imwrite(str(tmp_path / f"cam_{k:04d}.png"), image)
    out = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENCV_LOG_LEVEL": "ERROR"}
    proc = subprocess.Popen([sys.executable, "-m", "groundmap.cli._main", "record", "camera", str(tmp_path / "cam_%04d.png"),
                             "--api", "images", "--format", "png", "--quiet", "--mm-per-px", "1.25", "--out", str(out)],
                            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        proc.stdin.write(b"\n\n\n")
        proc.stdin.flush()
        deadline = time.monotonic() + 30
        frames = 0
        while frames < 3 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    frames = len(read_session(out))
                except UserError:
                    frames = 0
        assert frames == 3, proc.stderr.read().decode() if proc.poll() is not None else "timed out"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdin.close()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    with pytest.warns(SessionWarning, match="did not finish"):
        got = read_session(out)
    assert len(got) == 3
    for frame, image in zip(got.frames, images):
        np.testing.assert_array_equal(frame.image, image)
    assert got.frames[2].pose.y_m == pytest.approx(0.28) and math.isclose(got.frames[2].pose.x_m, 0)
