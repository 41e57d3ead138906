"""The benchmark suite: every method over many floors and three query sets, with a leaderboard.

As ann-benchmarks runs many datasets through one runner, the suite is a
matrix (:mod:`bench._matrix`) whose datasets are floors, each with its
``normal`` queries, ``hard`` queries and ``offmap`` queries, run by the same
runner (:func:`bench._runner.run_matrix`: one map per (method, floor),
resumable, local pool or Dask, progress bars). Only the reports differ
(:mod:`bench._suite_tables`, :mod:`bench._suite_plots`). The file
(``bench/suite.toml``)::

    tolerance_mm = 10
    crops = ["200x300", "120x160", "60x120"]
    leaderboard_crop = "120x160"
    methods = ["i20_ratio", "phase_corr"]
    data = "data/suite"               # recordings go to <data>/<floor>/

    [floors.asphalt]                  # keyword arguments of record_dataset
    floor = "asphalt"
    queries = 60
    offmap = 40

Every floor is recorded with ``hard = true`` into ``<data>/<floor>/`` the
first time (survey.mcap, queries.mcap, hard.mcap, offmap.mcap).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from .._parallel import process_pool, usable_cores
from ..errors import UserError
from . import _worker as worker
from ._crops import FULL, parse_crop
from ._lock import run_lock
from ._matrix import (
    HARD_SET,
    OFFMAP_SET,
    QUERIES,
    Matrix,
    check_table,
    files_folder,
    parse_matrix,
    read_toml,
    relative_to,
)
from ._provenance import provenance
from ._runner import check_out, ensure_recorded, find_copies, make_scratch_folder, output_folder, prepare, run_matrix
from ._suite_tables import write_suite_tables

_KEYS = {"tolerance_mm", "crops", "leaderboard_crop", "methods", "data", "floors"}
_FLOOR_KEYS = {"floor", "seed", "floor_size_mm", "queries", "offmap"}
SET_FILES = {QUERIES: "queries.mcap", HARD_SET: "hard.mcap", OFFMAP_SET: "offmap.mcap"}


@dataclass(frozen=True)
class Suite:
    """The suite as a matrix of floors, and the crop its leaderboard shows."""

    matrix: Matrix
    leaderboard_crop: str


def default_suite_path():
    """The suite shipped with the package (``bench/suite.toml``)."""
    return resources.files("groundmap.bench") / "suite.toml"


def _floor_dataset(name: str, table, data: Path, where: str) -> dict:
    check_table(table, _FLOOR_KEYS, where, f"[floors.{name}]")
    recipe = {"floor": name, **table, "hard": True}
    folder = data / name
    return {"survey": str(folder / "survey.mcap"), **{key: str(folder / f) for key, f in SET_FILES.items()},
            "synthetic": recipe}


def parse_suite(data: dict, where: str = "suite", folder: Path | None = None) -> Suite:
    """Build a :class:`Suite` from the parsed TOML ``data``; ``where`` names the source in errors,
    a relative ``data`` folder starts from ``folder`` (:func:`bench._matrix.files_folder`)."""
    unknown, missing = set(data) - _KEYS, _KEYS - set(data)
    if unknown or missing:
        raise UserError(f"{where}: unknown key(s) {sorted(unknown)} / missing key(s) {sorted(missing)}; "
                        f"a suite has {sorted(_KEYS)}")
    floors = data["floors"]
    if not isinstance(floors, dict) or not floors:
        raise UserError(f"{where}: [floors] must hold at least one [floors.NAME] table")
    recordings = Path(relative_to(folder, data["data"]))
    matrix = parse_matrix({"tolerance_mm": data["tolerance_mm"], "crops": data["crops"], "parts": [FULL],
                           "methods": data["methods"],
                           "datasets": {n: _floor_dataset(n, t, recordings, where) for n, t in floors.items()}},
                          where)
    crop = str(data["leaderboard_crop"])
    parse_crop(crop)
    if crop not in matrix.crops:
        raise UserError(f"{where}: leaderboard_crop {crop!r} is not one of the crops {list(matrix.crops)}")
    return Suite(matrix, crop)


def load_suite(path=None) -> Suite:
    """Read a suite file (default: the packaged ``bench/suite.toml``)."""
    source = default_suite_path() if path is None else Path(path)
    return parse_suite(read_toml(source, "suite"), str(source), files_folder(source))


def with_suite_overrides(suite: Suite, matrix: Matrix) -> Suite:
    """The suite with the command line's choices (methods, floors, tolerance) applied to its matrix."""
    if suite.leaderboard_crop not in matrix.crops:
        raise UserError(f"--crops {','.join(matrix.crops)}: the leaderboard needs {suite.leaderboard_crop}")
    return replace(suite, matrix=matrix)


def _ready_floor(spec, folder: Path, matrix: Matrix, picture: bool) -> str:
    """Record one floor when its files are missing, find its off-map copies (kept in
    ``<floor>/groups/``, where the runner reads them back) and, with ``picture``, draw its
    ``floor.png`` (it needs the recordings only): a floor's serial work, for one process."""
    ensure_recorded(spec, progress=False)
    run = prepare(spec, folder, matrix)
    make_scratch_folder(folder / "groups")
    find_copies(run)
    if picture:
        _floor_picture(run)
    return spec.name


def ready_floors(suite: Suite, out: Path, workers: int | None = None, progress: bool = True,
                 pictures: bool = False) -> bool:
    """Record the missing floors, find every floor's off-map copies and (``pictures``) draw each
    floor's picture, a floor per worker process; False when there are fewer than two to share.

    The runner does the first two floor by floor with one core busy
    (recording before its pool starts, the copies after it ends), and the
    suite draws the floors after the runner; done here first, the floors
    share the cores. A floor that is ready reads its cache and costs a second.
    """
    specs = suite.matrix.datasets
    count = min(workers or usable_cores(), len(specs))
    if count < 2:
        return False
    if progress:
        print(f"groundmap: recording missing floors and finding off-map copies, {count} floors at a time",
              file=sys.stderr)
    with process_pool(count) as pool:
        for future in [pool.submit(_ready_floor, spec, output_folder(out, spec, suite.matrix), suite.matrix,
                                   pictures) for spec in specs]:
            future.result()
    return True


def _floor_frames(run) -> dict[str, np.ndarray]:
    """A survey frame and the first frame of each query set, by the names the suite shows."""
    survey = worker.load_session(run.spec.survey, run.spec.mm_per_px)
    frames = {"survey": survey.frames[len(survey) // 2].image}
    names = {QUERIES: "normal", HARD_SET: "hard", OFFMAP_SET: "offmap"}
    frames.update({names[key]: session.frames[0].image for key, session in run.sets.items()})
    return frames


def _floor_picture(run) -> None:
    """``<floor>/floor.png``: the recording's picture of the floor above a frame of each session."""
    from ._suite_plots import plot_floor

    picture = cv2.imread(str(Path(run.spec.survey).parent / "floor.png"))
    plot_floor(run.spec.name, picture, _floor_frames(run), run.folder / "floor.png")


def _map_picture(suite: Suite, run, trials: pd.DataFrame) -> None:
    """``<floor>/figures/map_<method>.png``: the default method's map (else the first method's) with
    the true and best places of its normal and hard queries at the leaderboard crop."""
    from ..methods import DEFAULT_METHOD
    from ..methods._map import GroundMap
    from ._plots import plot_map

    groups = {g.method.label: g for g in suite.matrix.groups() if g.dataset.name == run.spec.name
              and g.method.label not in run.failures}
    label = DEFAULT_METHOD if DEFAULT_METHOD in groups else next(iter(groups), None)
    if label is None or not run.map_file(groups[label]).exists():
        return
    (run.folder / "figures").mkdir(exist_ok=True)
    rows = trials[(trials["method"] == label) & (trials["set"] != OFFMAP_SET) & (trials["part"] == FULL)
                  & (trials["crop"] == suite.leaderboard_crop)]
    plot_map(GroundMap.load(run.map_file(groups[label])).gray, rows,
             f"{run.spec.name}, {label}: normal and hard queries at {suite.leaderboard_crop}",
             run.folder / "figures" / f"map_{label}.png")


def _write_figures(out: Path, suite: Suite, runs: list, floors: dict, floor_pictures: bool = True) -> None:
    from ._suite_plots import plot_accuracy_vs_ms, plot_precision_recall

    everything = pd.concat(list(floors.values()), ignore_index=True)
    plot_precision_recall(everything, suite.leaderboard_crop, out / "precision_recall.png")
    plot_accuracy_vs_ms(everything, out / "accuracy_vs_ms.png")
    for run in runs:
        if floor_pictures:
            _floor_picture(run)
        _map_picture(suite, run, floors[run.spec.name])


def run_suite(suite: Suite, out, *, workers: int | None = None, scheduler: str | None = None,
              force: bool = False, progress: bool = True, figures: bool = True) -> dict:
    """Run every method over every floor and set; write the leaderboard, tables and figures into ``out``.

    Parameters
    ----------
    suite : Suite
    out : path-like
        Output folder: ``leaderboard.md``, ``summary.json``, the two plots, and
        per floor ``<floor>/`` with ``trials.csv``, ``tables.md``, ``floor.png``.
    workers, scheduler, force, progress
        As for :func:`bench._runner.run_matrix`, which runs it. A method that
        fails on a floor is reported, not fatal.
    figures : bool
        Write the pictures.

    Returns
    -------
    dict
        The suite's summary (``summary.json``).
    """
    out = Path(out)
    check_out(suite.matrix, out)
    with run_lock(out):
        drawn = scheduler is None and ready_floors(suite, out, workers, progress, pictures=figures)
        results = run_matrix(suite.matrix, out, workers=workers, scheduler=scheduler, force=force,
                             progress=progress, keep_going=True)
        return _write_reports(out, suite, results, figures, floor_pictures=not drawn)


def _write_reports(out: Path, suite: Suite, results: list, figures: bool, floor_pictures: bool) -> dict:
    """The leaderboard, the tables and (``figures``) the plots of a finished matrix."""
    floors = {run.spec.name: trials for run, trials in results}
    failures = {(run.spec.name, label): reason for run, _ in results for label, reason in run.failures.items()}
    summary = write_suite_tables(out, floors, [m.label for m in suite.matrix.methods], list(suite.matrix.crops),
                                 suite.leaderboard_crop, suite.matrix.tolerance_mm, failures,
                                 provenance(suite.matrix))
    if figures:
        _write_figures(out, suite, [run for run, _ in results], floors, floor_pictures)
    return summary
