"""A full disk, a read-only folder or Ctrl-C in the middle of a write: one line, nothing partial left.

The full disk is a real 64 KB tmpfs when the tests run as root (else every
write into the folder fails with ENOSPC by a patched ``open``); the
read-only folder a real read-only bind mount as root (else ``chmod``).
"""

from __future__ import annotations

import builtins
import errno
import io
import os
import shutil
import subprocess
from pathlib import Path

import cv2
import pytest

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, read_session
from groundmap.datasets._session_decode import read_session as read_any_session
from groundmap.datasets.synthetic import record_dataset

COMMANDS = [
    "record images {d}/shots --mm-per-px 1.25 --out {o}/s.mcap",
    "track --map {d}/floor.gmap {d}/queries.mcap --out {o}/t.mcap --quiet",
    "export {d}/survey.mcap --out {o}/frames",
    "record synthetic --columns 2 --stops 3 --queries 4 --offmap 2 --out {o}/synthetic",
    "map build --method i20_ratio --survey {d}/survey.mcap --out {o}/floor.gmap",
    "recover {d}/survey.mcap --out {o}/r.mcap",
    "import tum {d}/tumds --mm-per-px 0.1 --out {o}/tum.mcap",
]


@pytest.fixture(scope="module")
def floor(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("os-errors")
    written = record_dataset(d / "data", plan=SurveyPlan(columns=2, stops=3), offmap=0, sittings=1)
    for name in ("survey", "queries"):
        shutil.copy(written[name], d / f"{name}.mcap")
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(d / "survey.mcap"),
                 "--out", str(d / "floor.gmap")]) == 0
    frames = [f.image for f in read_session(d / "queries.mcap").frames[:4]]
    (d / "shots").mkdir()
    (d / "tumds" / "rgb").mkdir(parents=True)
    for k, image in enumerate(frames):
        cv2.imwrite(str(d / "shots" / f"shot_{k}.png"), image)
        cv2.imwrite(str(d / "tumds" / "rgb" / f"{k}.png"), image)
    (d / "tumds" / "image_names.txt").write_text("".join(f"{k}.png\n" for k in range(4)))
    (d / "tumds" / "times.txt").write_text("".join(f"{k + 1}.0\n" for k in range(4)))
    (d / "tumds" / "groundtruth.txt").write_text("".join(f"{k + 1}.0 {0.01 * k} 0 0 0 0 0 1\n" for k in range(4)))
    return d


def _mounted(args: list[str]) -> bool:
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    return subprocess.run(["mount", *args], capture_output=True).returncode == 0


@pytest.fixture
def full_disk(tmp_path, monkeypatch) -> Path:
    """A folder on a disk with 64 KB free."""
    folder = tmp_path / "full"
    folder.mkdir()
    if _mounted(["-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)]):
        yield folder
        subprocess.run(["umount", str(folder)], check=True)
        return
    real_open = builtins.open

    class Full:
        """A file on the full disk: it opens, but every write fails as a full disk's does."""

        def __init__(self, handle):
            self._handle = handle

        def write(self, data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __getattr__(self, name):
            return getattr(self._handle, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._handle.close()

    def no_space(file, mode="r", *args, **kwargs):
        handle = real_open(file, mode, *args, **kwargs)
        if isinstance(file, (str, os.PathLike)) and any(c in mode for c in "wax") \
                and Path(os.path.abspath(file)).is_relative_to(folder):
            return Full(handle)
        return handle

    monkeypatch.setattr(builtins, "open", no_space)
    monkeypatch.setattr(io, "open", no_space)
    yield folder


@pytest.fixture
def read_only(tmp_path) -> Path:
    """A folder nobody may write into."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    if _mounted(["--bind", "-o", "ro", str(folder), str(folder)]):
        yield folder
        subprocess.run(["umount", str(folder)], check=True)
        return
    if os.geteuid() == 0:
        pytest.skip("root without mount: no read-only folder to be had")
    folder.chmod(0o555)
    yield folder
    folder.chmod(0o755)


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _fails_in_one_line(argv: str, floor: Path, out: Path, capfd, wanted: str) -> None:
    capfd.readouterr()
    status = main(argv.format(d=floor, o=out).split())
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert status == 2 and "Traceback" not in err, err
    assert lines[-1].startswith("groundmap: error: ") and str(out) in lines[-1] and wanted in lines[-1], err


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: a.split(" --")[0])
def test_a_full_disk_is_one_line_and_leaves_nothing(floor, full_disk, capfd, argv):
    _fails_in_one_line(argv, floor, full_disk, capfd, "the disk is full")
    assert _files(full_disk) == []


@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: a.split(" --")[0])
def test_a_read_only_folder_is_refused_before_any_work(floor, read_only, capfd, argv):
    _fails_in_one_line(argv, floor, read_only, capfd, "cannot write here")
    assert _files(read_only) == []


def _interrupt_on_call(monkeypatch, owner, name: str, call: int) -> None:
    """Make the ``call``-th call of ``owner.name`` a Ctrl-C."""
    real, calls = getattr(owner, name), []

    def wrapped(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(owner, name, wrapped)


def test_ctrl_c_in_an_export_leaves_no_picture(floor, tmp_path, monkeypatch, capfd):
    from groundmap.datasets import _export as export

    _interrupt_on_call(monkeypatch, export.cv2, "imencode", 3)
    assert main(["export", str(floor / "survey.mcap"), "--out", str(tmp_path / "frames")]) == 130
    assert _files(tmp_path) == []


def test_ctrl_c_in_a_map_build_leaves_neither_map_nor_preview(floor, tmp_path, monkeypatch):
    from groundmap.methods.mosaic import _preview as preview

    _interrupt_on_call(monkeypatch, preview.cv2, "imencode", 1)
    out = tmp_path / "floor.gmap"
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(floor / "survey.mcap"),
                 "--out", str(out)]) == 130
    assert _files(tmp_path) == []


def test_ctrl_c_in_a_synthetic_set_leaves_none_of_it(tmp_path, monkeypatch):
    from groundmap.datasets.synthetic import _dataset as dataset

    _interrupt_on_call(monkeypatch, dataset, "write_session", 2)
    assert main(["record", "synthetic", "--columns", "2", "--stops", "2", "--queries", "2", "--offmap", "2",
                 "--out", str(tmp_path / "set")]) == 130
    assert _files(tmp_path) == []


def test_ctrl_c_in_a_recording_keeps_a_whole_file_and_exits_130(floor, tmp_path, monkeypatch):
    from groundmap.datasets import _mcap_writer as mcap_writer

    _interrupt_on_call(monkeypatch, mcap_writer.SessionWriter, "add", 3)
    out = tmp_path / "s.mcap"
    assert main(["record", "images", str(floor / "shots"), "--mm-per-px", "1.25", "--out", str(out)]) == 130
    assert len(read_any_session(out, require_poses=False)) == 2 and _files(tmp_path) == ["s.mcap"]


@pytest.mark.parametrize("where", ["_definitions", "records"], ids=["at-the-start", "while-copying"])
def test_ctrl_c_in_a_recovery_leaves_no_copy_and_exits_130(floor, tmp_path, monkeypatch, capfd, where):
    from groundmap.datasets import _recover as recover

    _interrupt_on_call(monkeypatch, recover if where == "_definitions" else recover.McapScan, where, 1)
    assert main(["recover", str(floor / "survey.mcap"), "--out", str(tmp_path / "r.mcap")]) == 130
    assert _files(tmp_path) == [] and "Traceback" not in capfd.readouterr().err
