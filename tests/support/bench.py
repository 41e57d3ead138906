"""Shared helpers of the bench tests: a tiny dataset on disk and the example plugin method.

The tiny dataset cuts frames from one smooth random texture at known pixel
positions, so every truth is planted: a 2-column × 4-stop survey of 48×64
frames (1.25 mm/px), 6 queries (4 within columns, 2 between) and 3 off-map
queries from a part of the texture the survey never saw.
"""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

from groundmap.datasets import Frame, Pose, Session, SurveyPlan, write_session
from support.paths import TESTS
from support.textures import smooth_noise, to_uint8

PLUGIN_DIR = TESTS / "plugin_example"
MM_PER_PX = 1.25
FRAME = (48, 64)                    # H, W
ORIGIN_TL = (100, 100)              # texture px of the first frame's top-left (x, y)
COLUMN_STEP, STOP_STEP = 56, 30     # texture px
COLUMNS, STOPS = 2, 4
WITHIN_TL = [(100, 108), (100, 140), (156, 112), (156, 150)]   # top-left (x, y) of within queries
BETWEEN_TL = [(128, 115), (128, 145)]
OFFMAP_TL = [(300, 250), (250, 320), (320, 320)]
TINY_ARGS = ["--crops", "24x32,12x16", "--parts", "full,top,middle,bottom", "--tolerance-mm", "3"]


def pose_of(top_left, shift_px=0.0) -> Pose:
    """Floor pose of a frame whose top-left texture pixel is ``top_left``; x moved by ``shift_px``."""
    h, w = FRAME
    s = MM_PER_PX / 1000.0
    return Pose((top_left[0] + (w - 1) / 2 + shift_px) * s, (top_left[1] + (h - 1) / 2) * s, 0.0)


def cut_frames(tex, top_lefts, shifts=None) -> list[Frame]:
    h, w = FRAME
    shifts = shifts or [0.0] * len(top_lefts)
    return [Frame(i, (i + 1) * 10**8, tex[y:y + h, x:x + w].copy(), pose_of((x, y), d))
            for i, ((x, y), d) in enumerate(zip(top_lefts, shifts))]


def survey_top_lefts() -> list[tuple[int, int]]:
    return [(ORIGIN_TL[0] + c * COLUMN_STEP, ORIGIN_TL[1] + k * STOP_STEP)
            for c in range(COLUMNS) for k in range(STOPS)]


def tiny_plan() -> SurveyPlan:
    first = pose_of(ORIGIN_TL)
    return SurveyPlan(COLUMNS, STOPS, COLUMN_STEP * MM_PER_PX, STOP_STEP * MM_PER_PX, first.x_m, first.y_m)


def texture(seed=0, clone_offmap=False):
    """The tiny dataset's floor (texture pixel (x, y) lies at floor (x, y)·s); with ``clone_offmap`` the
    first off-map view's patch is a clone of the first within query's (a copy inside the map)."""
    tex = to_uint8(smooth_noise((400, 400), seed, sigma=1.5))
    if clone_offmap:
        (x, y), (cx, cy), (h, w) = OFFMAP_TL[0], WITHIN_TL[0], FRAME
        tex[y:y + h, x:x + w] = tex[cy:cy + h, cx:cx + w]
    return tex


def make_dataset(folder: Path, *, column_shift_px=(0.0, 0.0), true_poses=True, seed=0,
                 free_path=False, clone_offmap=False) -> dict[str, Path]:
    """Write survey.mcap, queries.mcap and offmap.mcap into ``folder``.

    ``column_shift_px[c]`` moves the *recorded* x of column c's survey frames
    (odometry error); the metadata's ``true_poses`` keep the real ones. With
    ``free_path`` the survey says it is a drive (no grid plan); ``clone_offmap``
    as for :func:`texture`.
    """
    folder.mkdir(parents=True, exist_ok=True)
    tex = texture(seed, clone_offmap)
    tls = survey_top_lefts()
    shifts = [column_shift_px[k // STOPS] for k in range(len(tls))]
    meta = {"path": "drive"} if free_path else {"plan": tiny_plan().to_dict()}
    if true_poses:
        meta["true_poses"] = [[p.x_m, p.y_m, p.yaw] for p in (pose_of(tl) for tl in tls)]
    sessions = {
        "survey": Session(cut_frames(tex, tls, shifts), MM_PER_PX, "survey", meta),
        "queries": Session(cut_frames(tex, WITHIN_TL + BETWEEN_TL), MM_PER_PX, "queries", {}),
        "offmap": Session(cut_frames(tex, OFFMAP_TL), MM_PER_PX, "queries", {}),
    }
    return {name: write_session(s, folder / f"{name}.mcap", image_format="png") for name, s in sessions.items()}


def dataset_args(paths: dict[str, Path]) -> list[str]:
    return ["--survey", str(paths["survey"]), "--queries", str(paths["queries"]), "--offmap", str(paths["offmap"])]


def fake_install(site: Path) -> Path:
    """Install the example plugin's metadata into ``site`` as pip would (a dist-info with its entry points).

    The entry points are read from the plugin's own pyproject.toml, so the
    test exercises what the package declares. Returns ``site``.
    """
    project = tomllib.loads((PLUGIN_DIR / "pyproject.toml").read_text())["project"]
    dist = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir(parents=True, exist_ok=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                                   f"Version: {project['version']}\n")
    lines = []
    for group, entries in project["entry-points"].items():
        lines += [f"[{group}]", *(f"{k} = {v}" for k, v in entries.items()), ""]
    (dist / "entry_points.txt").write_text("\n".join(lines))
    return site


def use_plugin(monkeypatch, tmp_path: Path) -> list[str]:
    """Make the example plugin importable and discoverable here and in child processes.

    Returns the ``PYTHONPATH`` entries it set (for subprocesses and Dask workers).
    """
    from groundmap.methods import _registry as registry

    site = fake_install(tmp_path / "site")
    entries = [str(PLUGIN_DIR), str(site), str(TESTS)]
    for entry in reversed(entries):
        monkeypatch.syspath_prepend(entry)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(entries + [os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_plugins_loaded", False)
    return entries


def groundmap(argv: list[str]) -> int:
    """Run the ``groundmap`` command in this process."""
    from groundmap.cli._main import main

    return main(argv)


def register_test_methods() -> None:
    """Register ``example_broken`` (fails on every locate), ``example_nan`` (answers a place that is not
    a number on every other query) and ``example_slow`` (sleeps ``BENCH_TEST_SLEEP_S`` seconds per
    locate) beside the example plugin."""
    import time

    from example_plugin import MeanMosaicNCC

    from groundmap.methods import Estimate, available, register

    class Broken(MeanMosaicNCC):
        name = "example_broken"

        def locate(self, gmap, image, **kw):
            raise RuntimeError("planted failure")

    class NaNPlace(MeanMosaicNCC):
        name = "example_nan"

        def locate(self, gmap, image, **kw):
            if int(image.sum()) % 2:
                return Estimate(float("nan"), 0.0)
            return super().locate(gmap, image, **kw)

    class Slow(MeanMosaicNCC):
        name = "example_slow"

        def locate(self, gmap, image, **kw):
            time.sleep(float(os.environ.get("BENCH_TEST_SLEEP_S", "0")))
            return super().locate(gmap, image, **kw)

    for cls in (Broken, NaNPlace, Slow):
        if cls.name not in available():
            register(cls)


def child_command(argv: list[str]) -> list[str]:
    """A ``python -c`` command line running ``groundmap argv`` with the test methods registered."""
    script = ("import sys, support.bench as s; s.register_test_methods(); "
              f"sys.exit(s.groundmap({argv!r}))")
    return [sys.executable, "-c", script]
