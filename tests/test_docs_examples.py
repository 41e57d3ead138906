"""Every docs page works when a reader follows it in order.

Each page (README.md, docs/*.md) is one test: in one fresh folder holding
what a clone holds, the README's set-up blocks run first (the ones after a
``<!-- set-up -->`` line: ``make setup`` and activating ``.venv``), then the
page's fenced ``sh``/``bash``/``console``/``python`` blocks in order, all in
one bash session as a reader's shell would (a ``cd`` or an activated venv
carries on to the next block), unless the line before the fence is
``<!-- not-run: reason -->``. Nothing is prepared for a page: what it reads,
it records or makes first. The folder's ``.venv`` stands for a ``make setup``
already done (its ``bin`` is this interpreter's, its stamp newer than
``pyproject.toml``), and this environment is taken off ``PATH``, so a page
that forgets the set-up fails. ``toml`` blocks are parsed, and the ones that
are benchmark matrices are checked the way ``groundmap bench`` checks them
before it works. A fence without a language is refused, so an example cannot
escape by leaving the language out (``text`` is the language of output and
layouts).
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

import pytest

from groundmap.bench._matrix import check_runnable, parse_matrix

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUN = {"sh", "bash", "console", "python"}
NOT_RUN = re.compile(r"^<!--\s*not-run:\s*(?P<reason>.*?)\s*-->$")
SET_UP = "<!-- set-up -->"
FENCE = re.compile(r"^(?P<indent>\s*)(?P<fence>```+)(?P<lang>[\w+-]*)\s*$")
TIMEOUT_S = 900   # a whole page, under load


@dataclass(frozen=True)
class Block:
    """One fenced block: where it is, its language, its text, why it is not run (if so) and whether it is
    a set-up block (run before every page)."""

    file: Path
    line: int
    lang: str
    code: str
    not_run: str | None
    setup: bool = False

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
        blocks.append(Block(path, k + 1, opening["lang"], code, marker["reason"] if marker else None,
                            before == SET_UP))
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


def _clone(folder: Path) -> Path:
    """``folder`` as a fresh clone after ``make setup``: the tracked files but the committed results (no
    example reads them), and a ``.venv`` whose ``bin`` is this environment's."""
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
    for name in tracked.decode().split("\0"):
        source = REPO / name
        if name and not name.startswith("results/") and source.is_file():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, folder / name)
    venv = folder / ".venv"
    venv.mkdir()
    (venv / "bin").symlink_to(Path(sys.prefix) / "bin", target_is_directory=True)
    (venv / ".installed").touch()   # newer than pyproject.toml: make setup has nothing left to do
    return folder


def _shell(block: Block, scripts: Path) -> str:
    """The lines a reader types for ``block`` (a python block: its text saved as a file, then run)."""
    if block.lang == "python":
        script = scripts / f"{block.file.stem}-{block.line}.py"
        script.write_text(block.code)
        return f"python {script}\n"
    if block.lang == "console":
        return "\n".join(line[2:] for line in block.code.splitlines() if line.startswith("$ ")) + "\n"
    return block.code


def _reader_env() -> dict:
    """The environment of a new shell: this interpreter's ``bin`` off ``PATH``, no venv active."""
    own = str(Path(sys.prefix) / "bin")
    path = os.pathsep.join(p for p in os.environ.get("PATH", "").split(os.pathsep) if p and p != own)
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME")}
    return {**env, "PATH": path, "MPLBACKEND": "Agg"}


SETUP = [b for b in RUNNABLE if b.file.name == "README.md" and b.setup]
PAGES = [path for path in DOCUMENTS if any(b.file == path for b in RUNNABLE if not b.setup)]
MARK = "@@ docs block "


def test_the_readme_has_a_set_up_that_puts_groundmap_on_path():
    assert SETUP, "README.md needs its set-up block (a <!-- set-up --> line before the fence)"
    assert any("activate" in b.code for b in SETUP) and any("make setup" in b.code for b in SETUP)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_page_runs_in_order_after_the_readme_set_up(page, tmp_path):
    folder = _clone(tmp_path / "clone")
    scripts = tmp_path / "scripts"
    scripts.mkdir()
    blocks = SETUP + [b for b in RUNNABLE if b.file == page and not b.setup]
    script = "".join(f"echo '{MARK}{b.name}' >&2\n{_shell(b, scripts)}" for b in blocks)
    done = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=folder, env=_reader_env(),
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    failed = done.stderr.rsplit(MARK, 1)[-1].split("\n", 1)[0] if MARK in done.stderr else "before any block"
    block = next((b for b in blocks if b.name == failed), None)
    assert done.returncode == 0, (f"{page.name}: {failed} ({block.lang if block else '?'}) exited {done.returncode}"
                                  f"\n--- example\n{block.code if block else ''}--- stdout\n{done.stdout[-3000:]}"
                                  f"--- stderr\n{done.stderr.rsplit(MARK, 1)[-1][-2500:]}")
