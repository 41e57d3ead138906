"""Every example in README.md and docs/*.md runs as written.

Fenced ``sh``/``bash``/``console``/``python`` blocks are run in a fresh copy of
a small workspace (a tiny synthetic dataset in ``data/default`` and beside it,
three query pictures, ``shots/`` with ``poses.csv``, a short ``drive.mp4``,
``.venv`` pointing at this interpreter's environment),
unless the line before the fence is ``<!-- not-run: reason -->``. ``toml``
blocks are parsed, and the ones that are benchmark matrices are checked the
way ``groundmap bench`` checks them before it works. A fence without a
language is refused, so an example cannot escape by leaving the language out
(``text`` is the language of output and layouts).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import cv2
import pytest

from groundmap.bench.matrix import check_runnable, parse_matrix
from groundmap.datasets import read_session

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUN = {"sh", "bash", "console", "python"}
NOT_RUN = re.compile(r"^<!--\s*not-run:\s*(?P<reason>.*?)\s*-->$")
FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>```+)(?P<lang>[\w+-]*)\s*$")
TIMEOUT_S = 240


@dataclass(frozen=True)
class Block:
    """One fenced block: where it is, its language, its text and why it is not run (if so)."""

    file: Path
    line: int
    lang: str
    code: str
    not_run: str | None

    @property
    def name(self) -> str:
        return f"{self.file.relative_to(REPO)}:{self.line}"


def fenced_blocks(path: Path) -> list[Block]:
    """The fenced blocks of a markdown file, in order."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, k = [], 0
    while k < len(lines):
        opening = FENCE.match(lines[k])
        if not opening:
            k += 1
            continue
        end = k + 1
        while end < len(lines) and lines[end].strip() != opening["fence"]:
            end += 1
        before = lines[k - 1].strip() if k else ""
        marker = NOT_RUN.match(before)
        indent = len(opening["indent"])
        code = "\n".join(line[indent:] for line in lines[k + 1:end]) + "\n"
        blocks.append(Block(path, k + 1, opening["lang"], code, marker["reason"] if marker else None))
        k = end + 1
    return blocks


ALL_BLOCKS = [block for path in DOCUMENTS for block in fenced_blocks(path)]
RUNNABLE = [b for b in ALL_BLOCKS if b.lang in RUN and b.not_run is None]


def test_every_fence_has_a_language_and_every_marker_a_reason():
    untagged = [b.name for b in ALL_BLOCKS if not b.lang]
    assert not untagged, f"fences without a language (sh/python to run, text for output): {untagged}"
    silent = [b.name for b in ALL_BLOCKS if b.not_run is not None and not b.not_run]
    assert not silent, f"<!-- not-run: --> needs a reason: {silent}"
    assert len(RUNNABLE) >= 8, "most examples should run"


@pytest.mark.parametrize("block", [b for b in ALL_BLOCKS if b.lang == "toml"], ids=lambda b: b.name)
def test_toml_examples_parse_and_matrices_are_runnable(block):
    data = tomllib.loads(block.code)
    if "datasets" in data:
        check_runnable(parse_matrix(data, block.name))


@pytest.fixture(scope="session")
def workspace(tmp_path_factory) -> Path:
    """A folder like a user's checkout after a small recording, shared (read-only) by every example."""
    from groundmap.datasets import SurveyPlan
    from groundmap.datasets.synthetic import record_dataset

    base = tmp_path_factory.mktemp("docs-workspace")
    written = record_dataset(base / "data" / "default", plan=SurveyPlan(columns=2, stops=3), offmap=5,
                             sittings=1)
    for name in ("survey", "queries", "offmap"):
        shutil.copy(written[name], base / f"{name}.mcap")
    queries = read_session(written["queries"])
    for name, frame in zip(("query.png", "query1.png", "query2.png"), queries.frames):
        cv2.imwrite(str(base / name), frame.image)
    (base / "shots").mkdir()
    rows = ["file,x_m,y_m,yaw"]
    for k, frame in enumerate(queries.frames[:4]):
        cv2.imwrite(str(base / "shots" / f"shot_{k}.png"), frame.image)
        rows.append(f"shot_{k}.png,{frame.pose.x_m},{frame.pose.y_m},{frame.pose.yaw}")
    (base / "poses.csv").write_text("\n".join(rows) + "\n")
    height, width = queries.frames[0].image.shape[:2]
    video = cv2.VideoWriter(str(base / "drive.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 2, (width, height))
    for frame in queries.frames[:6]:   # three seconds at 2 frames/s
        video.write(frame.image)
    video.release()
    (base / ".venv").symlink_to(sys.prefix, target_is_directory=True)
    return base


def _script(block: Block) -> list[str]:
    """The command that runs ``block`` (its text in a file beside it)."""
    if block.lang == "python":
        return [sys.executable, "example.py"]
    code = block.code
    if block.lang == "console":
        commands = [line[2:] for line in code.splitlines() if line.startswith("$ ")]
        code = "\n".join(commands) + "\n"
    return ["bash", "-euo", "pipefail", "-c", code]


@pytest.mark.parametrize("block", RUNNABLE, ids=lambda b: b.name)
def test_example_runs(block, workspace, tmp_path):
    folder = tmp_path / "ws"
    shutil.copytree(workspace, folder, symlinks=True)
    (folder / "example.py").write_text(block.code)
    env = {**os.environ, "PATH": f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg"}
    done = subprocess.run(_script(block), cwd=folder, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    assert done.returncode == 0, (f"{block.name} ({block.lang}) exited {done.returncode}\n--- example\n"
                                  f"{block.code}--- stdout\n{done.stdout[-3000:]}--- stderr\n{done.stderr[-1500:]}")
