"""Two commands writing one output at once: one is refused naming the other's pid, the other's output is whole.

Each writing command claims its outputs before it works (datasets.lock), so
the refusal comes at once, and each output is written beside its name and
renamed into place (datasets.atomic), so a reader never sees half a file and
a set of outputs (a map and its preview, an export) comes from one run.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest
from mcap.reader import make_reader

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, read_session
from groundmap.datasets._lock import lock_path
from groundmap.datasets._mcap_io import load_bag
from groundmap.datasets.synthetic import record_dataset
from groundmap.methods import GroundMap
from support.paths import REPO
from support.processes import interruptible

ENV = {**os.environ, "OPENCV_LOG_LEVEL": "ERROR"}


@pytest.fixture(scope="module")
def floor(tmp_path_factory) -> Path:
    """A tiny survey, twelve queries (the slowed export of them outlasts the second writer's refusal by
    seconds), a map of the survey, and four pictures."""
    d = tmp_path_factory.mktemp("concurrent")
    written = record_dataset(d / "data", plan=SurveyPlan(columns=2, stops=3), queries=12, offmap=0, sittings=1)
    for name in ("survey", "queries"):
        shutil.copy(written[name], d / f"{name}.mcap")
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(d / "survey.mcap"),
                 "--out", str(d / "floor.gmap")]) == 0
    (d / "shots").mkdir()
    for k, frame in enumerate(read_session(d / "queries.mcap").frames[:4]):
        cv2.imwrite(str(d / "shots" / f"cam_{k:04d}.png"), frame.image)
    return d


def _groundmap(*argv: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "groundmap.cli._main", *argv], env=ENV, cwd=REPO,
                            preexec_fn=interruptible, **kwargs)


def _wait_for(path: Path, process: subprocess.Popen, timeout_s: float = 120) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert process.poll() is None, f"the first writer ended early ({process.returncode})"
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.05)


def _refused(argv: list[str], holder: int, capfd) -> None:
    capfd.readouterr()
    assert main(argv) == 2
    err = capfd.readouterr().err.strip()
    assert err.count("\n") == 0 and f"(pid {holder} on" in err and "is writing it" in err, err


def _mcap_is_sound(path: Path) -> int:
    """Messages in ``path`` read by the ``mcap`` library itself (not groundmap's reader)."""
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def test_a_second_recording_into_one_file_is_refused_and_the_first_is_whole(floor, tmp_path, capfd):
    out = tmp_path / "survey.mcap"
    first = _groundmap("record", "camera", str(floor / "shots" / "cam_%04d.png"), "--api", "images", "--quiet",
                       "--mm-per-px", "1.25", "--out", str(out), stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        _wait_for(lock_path(out), first)
        _refused(["record", "images", str(floor / "shots"), "--mm-per-px", "1.25", "--out", str(out), "--force"],
                 first.pid, capfd)
        first.stdin.write(b"\n\n\n\n")
        first.stdin.close()
        assert first.wait(timeout=120) == 0, first.stderr.read().decode()
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
        first.stderr.close()
    assert len(read_session(out)) == 4 and _mcap_is_sound(out) == 8
    assert not lock_path(out).exists()


def test_a_second_map_build_is_refused_and_the_map_and_preview_are_one_run(floor, tmp_path, capfd):
    out = tmp_path / "floor.gmap"
    first = _groundmap("map", "build", "--method", "i20_ratio", "--survey", str(floor / "survey.mcap"),
                       "--out", str(out), stderr=subprocess.PIPE)
    try:
        _wait_for(lock_path(out), first)
        _refused(["map", "build", "--method", "i20_ratio", "--survey", str(floor / "survey.mcap"),
                  "--out", str(out), "--force"], first.pid, capfd)
        assert first.wait(timeout=300) == 0, first.stderr.read().decode()
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
        first.stderr.close()
    assert GroundMap.load(out).method == "i20_ratio" and out.with_suffix(".png").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["floor.gmap", "floor.png"]


def test_a_second_track_is_refused_and_the_first_file_is_sound(floor, tmp_path, capfd):
    """The first ``track`` serves its live view until Ctrl-C: it is surely running when the second starts."""
    out = tmp_path / "t.mcap"
    first = _groundmap("track", "--map", str(floor / "floor.gmap"), str(floor / "queries.mcap"), "--out", str(out),
                       "--live-view", "--port", "0", "--playback-speed", "0", "--quiet",
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for(lock_path(out), first)
        _refused(["track", "--map", str(floor / "floor.gmap"), str(floor / "queries.mcap"), "--out", str(out),
                  "--force", "--quiet"], first.pid, capfd)
        _wait_for(out, first)
        first.send_signal(signal.SIGINT)
        first.wait(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
        first.stderr.close()
    assert _mcap_is_sound(out) > 0 and load_bag(out).complete
    assert not lock_path(out).exists()


@pytest.mark.parametrize("argv", [
    "record images {d}/shots --mm-per-px 1.25 --out {o}",
    "record synthetic --columns 2 --stops 2 --queries 2 --offmap 0 --out {o}",
    "export {d}/queries.mcap --out {o}",
    "map build --method i20_ratio --survey {d}/survey.mcap --out {o}",
    "map convert {d}/floor.gmap {o}",
    "recover {d}/survey.mcap --out {o}",
    "track --map {d}/floor.gmap {d}/queries.mcap --out {o}",
])
def test_every_writer_is_refused_while_another_holds_its_output(floor, tmp_path, capfd, argv):
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", "import sys; from groundmap.datasets._lock import claim; "
                               f"claim({str(out)!r}, name='x'); print('held', flush=True); sys.stdin.read()"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=ENV)
    try:
        assert holder.stdout.readline().strip() == b"held"
        _refused(argv.format(d=floor, o=out).split(), holder.pid, capfd)
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
        holder.stdout.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == []


SLOWED = ("import functools, sys, time, importlib\n"
          "owner = importlib.import_module({module!r})\n"
          "for name in {path!r}.split('.')[:-1]:\n"
          "    owner = getattr(owner, name)\n"
          "real = getattr(owner, {path!r}.split('.')[-1])\n"
          "setattr(owner, {path!r}.split('.')[-1], lambda *a, **k: (time.sleep(0.3), real(*a, **k))[1])\n"
          "from groundmap.cli._main import main\n"
          "sys.exit(main({argv!r}))\n")


@pytest.mark.parametrize("argv, module, path", [
    ("export {d}/queries.mcap --out {o}", "groundmap.datasets._export", "cv2.imencode"),
    ("record synthetic --columns 2 --stops 2 --queries 2 --offmap 0 --quiet --out {o}",
     "groundmap.datasets.synthetic._dataset", "write_session"),
], ids=["export", "record synthetic"])
def test_a_second_set_writer_is_refused_and_the_first_set_is_whole(floor, tmp_path, capfd, argv, module, path):
    out = tmp_path / "out"
    command = argv.format(d=floor, o=out).split()
    first = subprocess.Popen([sys.executable, "-c", SLOWED.format(module=module, path=path, argv=command)],
                             env=ENV, cwd=REPO, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
    try:
        _wait_for(lock_path(out), first)
        _refused([*command, "--force"], first.pid, capfd)
        assert first.wait(timeout=300) == 0, first.stderr.read().decode()
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
        first.stderr.close()
    names = sorted(p.name for p in out.iterdir())
    if "export" in argv:
        assert names == [f"frame_{k:06d}.png" for k in range(len(read_session(floor / "queries.mcap")))] \
            + ["poses.csv"]
    else:
        assert names == ["floor.png", "queries.mcap", "survey.mcap"] and len(read_session(out / "survey.mcap")) == 4
    assert not lock_path(out).exists()
