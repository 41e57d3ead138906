"""``groundmap recover``: a damaged file's intact frames, rewritten into a sound file."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import read_session, write_session
from groundmap.datasets._mcap_io import SessionWarning
from groundmap.datasets._recover import recover
from support.mcap import planted_session


def _damaged(tmp_path: Path):
    session = planted_session(30, height=96, width=128)
    write_session(session, tmp_path / "s.mcap", image_format="png", chunk_size=32 * 1024)
    data = bytearray((tmp_path / "s.mcap").read_bytes())
    middle = len(data) // 2
    data[middle:middle + 8] = b"\xde\xad\xbe\xef" * 2  # a damaged chunk in the middle
    (tmp_path / "bad.mcap").write_bytes(bytes(data[: int(len(data) * 0.85)]))  # and cut short
    return session


def test_recover_keeps_every_intact_frame_and_makes_a_sound_file(tmp_path, capsys):
    session = _damaged(tmp_path)
    with pytest.warns(SessionWarning):
        damaged = read_session(tmp_path / "bad.mcap")
    assert main(["recover", str(tmp_path / "bad.mcap"), "--out", str(tmp_path / "fixed.mcap")]) == 0
    assert "skipped 2 damaged part(s)" in capsys.readouterr().out
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fixed = read_session(tmp_path / "fixed.mcap")
    assert 20 <= len(fixed) < 30
    assert [f.stamp_ns for f in fixed.frames] == [f.stamp_ns for f in damaged.frames]
    by_stamp = {f.stamp_ns: f for f in session.frames}
    for frame in fixed.frames:
        np.testing.assert_array_equal(frame.image, by_stamp[frame.stamp_ns].image)
        want = by_stamp[frame.stamp_ns].pose
        assert (frame.pose.x_m, frame.pose.y_m, frame.pose.yaw) == pytest.approx((want.x_m, want.y_m, want.yaw))
    # frames lost inside columns: the grid no longer fits, so the copy is a free path a map builds from
    assert "plan" not in fixed.meta and fixed.meta["path"] == "free" and fixed.mm_per_px == 1.25
    assert main(["doctor", str(tmp_path / "fixed.mcap")]) == 0


def test_recovered_file_passes_pymcap_cli_doctor(tmp_path):
    exe = Path(sys.executable).with_name("pymcap-cli")
    if not exe.exists():
        pytest.skip("pymcap-cli is not installed (pip install -e .[test])")
    _damaged(tmp_path)
    result = recover(tmp_path / "bad.mcap", tmp_path / "fixed.mcap")
    assert sum(result.messages.values()) > 0 and len(result.damage) == 2
    done = subprocess.run([str(exe), "doctor", str(tmp_path / "fixed.mcap")], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stdout
    assert re.search(r"\b0\s+errors|passed MCAP doctor checks", done.stdout), done.stdout


def test_recover_refuses_to_overwrite(tmp_path, capsys):
    write_session(planted_session(2, height=8, width=8), tmp_path / "s.mcap")
    (tmp_path / "out.mcap").write_bytes(b"keep me")
    assert main(["recover", str(tmp_path / "s.mcap"), "--out", str(tmp_path / "out.mcap")]) == 2
    assert (tmp_path / "out.mcap").read_bytes() == b"keep me"
    assert main(["recover", str(tmp_path / "s.mcap"), "--out", str(tmp_path / "s.mcap"), "--force"]) == 2
    assert "--force" in capsys.readouterr().err
