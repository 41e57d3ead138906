"""Run the matrix: build each group's map once, locate every trial, store raw rows per group.

The parent reads each dataset once (counts, poses, splits), expands the
groups into trials and hands frozen definitions to workers: one task per
pending map to build (saved to ``<folder>/maps/<method>-<digest>.gmap``, one
per method and build-time config, so locate variants share it), and, as soon
as that map is built, the trials of its groups in chunks. When a
group's last chunk returns, its rows are joined with the truth and written atomically to
``<folder>/groups/<dataset>__<label>.csv`` with an identity file beside it;
a later run skips every group whose identity is unchanged, unless forced.
``trials.csv`` is then re-assembled atomically from the group files, so a
killed run loses only unfinished groups and never leaves a torn table.
A method that refuses a survey (a ``UserError`` from its map build: a grid
method given a free path) leaves its groups out with its one-line reason in
``DatasetRun.failures``; the tables show it as a dash. Off-map views whose
texture the map also holds are found once per dataset (:mod:`bench._copies`).
Metrics and tables are computed afterwards from ``trials.csv``
(:mod:`bench._tables`), never here.

Execution: a local process pool, or the same tasks on a Dask cluster
through a ``distributed.Client`` (:func:`groundmap._parallel.task_pool`).
"""

from __future__ import annotations

import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from .._parallel import task_pool
from ..datasets._atomic import atomic_path
from ..datasets._outputs import same_file
from ..datasets._plan import grid_plan
from ..datasets._session import Session
from ..errors import UserError
from ..methods._map import GroundMap
from . import _worker as worker
from ._copies import cached_copies, offmap_copies, truth_floor
from ._crops import Cut, cuts_for
from ._lock import run_lock
from ._map_costs import map_row, write_map_costs
from ._matrix import HARD_SET, OFFMAP_SET, QUERIES, DatasetSpec, Matrix, RunGroup, check_runnable
from ._trials import RAW_COLUMNS, read_table, trial_table, with_correct, write_table
from ._truth import query_splits, survey_true_poses


@dataclass
class DatasetRun:
    """One dataset as the parent sees it: its sessions, splits, cuts and output folder.

    ``splits`` gives the within/between split of each on-map set's queries
    (on a lane / between lanes when ``free_path``); ``failures`` the reason of
    each group (by method label) that failed in a run that keeps going, or
    whose method cannot map the survey; ``copies`` the off-map trials whose
    texture the map also holds (:mod:`bench._copies`), None when unknown.
    """

    spec: DatasetSpec
    folder: Path
    sets: dict
    splits: dict
    survey_poses: np.ndarray
    full: tuple[Cut, ...]
    partial: tuple[Cut, ...]
    free_path: bool = False
    failures: dict = field(default_factory=dict)
    copies: pd.DataFrame | None = None

    def group_file(self, group: RunGroup) -> Path:
        return self.folder / "groups" / f"{group.name}.csv"

    def map_file(self, group: RunGroup) -> Path:
        """One map per method and build-time config: the locate variants of a method share it."""
        return self.folder / "maps" / f"{group.method.method}-{worker.map_digest(group)}.gmap"

    def trials_file(self) -> Path:
        return self.folder / "trials.csv"


def output_folder(out: Path, spec: DatasetSpec, matrix: Matrix) -> Path:
    """``out`` for a one-dataset matrix, else ``out/<dataset>``."""
    return out if len(matrix.datasets) == 1 else out / spec.name


def ensure_recorded(spec: DatasetSpec, *, progress: bool = True) -> None:
    """Record a synthetic dataset whose files are missing (with the matrix's recipe)."""
    missing = [p for p in spec.paths() if not p.exists()]
    if not missing:
        return
    recipe = spec.recipe()
    if not recipe:
        raise UserError(f"{missing[0]}: no such file (dataset {spec.name!r}); record it or fix the path")
    try:
        from ..datasets.synthetic._dataset import dataset_plan, planned_frames, record_dataset
    except ImportError as exc:
        raise UserError(f"cannot record dataset {spec.name!r}: the synthetic generator is not available "
                        f"({exc}); give --survey and --queries") from exc
    out_dir = Path(spec.survey).parent
    options = ", ".join(f"{k}={v!r}" for k, v in recipe.items())
    print(f"groundmap: recording the synthetic dataset {spec.name!r} into {out_dir}/ ({options}); "
          "this is done once", file=sys.stderr)
    if recipe.get("path", "grid") != "grid":
        from ..datasets.synthetic._drive_sessions import record_drive

        record_drive(out_dir, progress=progress, **recipe)
    else:
        try:
            plan = dataset_plan(recipe.get("floor", "parquet"), floor_size_mm=recipe.get("floor_size_mm"))
            total = planned_frames(plan, offmap=int(recipe.get("offmap", 100)), queries=recipe.get("queries"),
                                   hard=bool(recipe.get("hard")))
        except UserError:      # a recipe record_dataset will refuse, with its own message
            total = None
        with tqdm(total=total, desc="recording", unit="frame", file=sys.stderr, disable=not progress) as bar:
            record_dataset(out_dir, progress=bar.update, **recipe)
    still = [str(p) for p in spec.paths() if not p.exists()]
    if still:
        raise UserError(f"dataset {spec.name!r}: recording did not write {still}; fix the paths in the matrix")


def _check_images(session: Session, path: str, size: tuple[int, int] | None = None) -> tuple[int, int]:
    if len(session) == 0:
        raise UserError(f"{path}: the session holds no frames")
    size = size or session.frames[0].image.shape[:2]
    for frame in session.frames:
        if frame.image.shape[:2] != size:
            raise UserError(f"{path}: frame {frame.index} is {frame.image.shape[1]}x{frame.image.shape[0]} px, "
                            f"others {size[1]}x{size[0]}; all query images must have one size")
    return size


def prepare(spec: DatasetSpec, folder: Path, matrix: Matrix) -> DatasetRun:
    """Read the dataset's sessions once and derive what every group of it needs."""
    survey = worker.load_session(spec.survey, spec.mm_per_px)
    if survey.mm_per_px is None:
        raise UserError(f"{spec.survey}: the session does not give its scale; "
                        "give --mm-per-px or mm_per_px in the matrix")
    queries = worker.load_session(spec.queries, spec.mm_per_px)
    size = _check_images(queries, spec.queries)
    poses = queries.poses_array()
    if np.isnan(poses).any():
        bad = int(np.flatnonzero(np.isnan(poses).any(axis=1))[0])
        raise UserError(f"{spec.queries}: query {bad} has no pose; the benchmark needs the true pose of "
                        "every query")
    sets = {QUERIES: queries}
    splits = {QUERIES: query_splits(survey, poses)}
    for name, path in ((HARD_SET, spec.hard), (OFFMAP_SET, spec.offmap)):
        if path:
            sets[name] = worker.load_session(path, spec.mm_per_px)
            _check_images(sets[name], path, size)
    if HARD_SET in sets:
        hard_poses = sets[HARD_SET].poses_array()
        if np.isnan(hard_poses).any():
            raise UserError(f"{spec.hard}: a query has no pose; the benchmark needs the true pose of every query")
        splits[HARD_SET] = query_splits(survey, hard_poses)
    survey_poses, source = survey_true_poses(survey)
    if source == "recorded":
        print(f"groundmap: {spec.survey} has no true_poses; the map-relative truth uses its recorded "
              "poses, so their odometry error counts as localization error", file=sys.stderr)
    full, partial = cuts_for(matrix.crops, matrix.parts, size)
    return DatasetRun(spec, folder, sets, splits, survey_poses, full, partial, free_path=grid_plan(survey) is None)


def find_copies(run: DatasetRun) -> None:
    """Set ``run.copies``: which off-map trials show texture the map also holds (cached in ``groups/``)."""
    if OFFMAP_SET not in run.sets:
        return
    survey = worker.load_session(run.spec.survey, run.spec.mm_per_px)

    def compute():
        truth = truth_floor(run.spec)
        if truth is None:
            return None
        return offmap_copies(truth, run.sets[OFFMAP_SET], run.full, run.survey_poses,
                             survey.frames[0].image.shape[:2], survey.mm_per_px)

    run.copies = cached_copies(run.folder / "groups", run.spec, compute)


def make_scratch_folder(folder: Path) -> None:
    """Create a folder of rebuildable files (maps, group rows) that git should not track."""
    ignore = folder / ".gitignore"
    if not ignore.exists():
        with atomic_path(ignore) as tmp:
            tmp.write_text("# written by groundmap bench: rebuilt on demand, not committed\n*\n")


def group_trials(run: DatasetRun, group: RunGroup):
    n_offmap = len(run.sets[OFFMAP_SET]) if OFFMAP_SET in run.sets else 0
    n_hard = len(run.sets[HARD_SET]) if HARD_SET in run.sets else 0
    return group.trials(run.splits[QUERIES], n_offmap, run.full, run.partial, n_hard=n_hard)


def _identity_file(run: DatasetRun, group: RunGroup) -> Path:
    return run.group_file(group).with_suffix(".json")


def is_finished(run: DatasetRun, group: RunGroup) -> bool:
    """Whether the group's rows are stored for exactly this definition, these files and today's columns."""
    try:
        stored = json.loads(_identity_file(run, group).read_text())
    except (OSError, ValueError):
        return False
    return (run.group_file(group).exists() and stored.get("identity") == group.identity()
            and stored.get("columns") == RAW_COLUMNS)


def _finish_group(run: DatasetRun, group: RunGroup, trials, rows: list[tuple], build_s: float) -> None:
    # The truth needs the map's placements and scale, not its features: those stay on disk (the
    # parent would otherwise read every map while the workers use the cores).
    gmap = GroundMap.load(run.map_file(group), lazy_bytes=0)
    table = trial_table(trials, rows, dataset=run.spec.name, method=group.method.label, sets=run.sets,
                        splits=run.splits, survey_poses=run.survey_poses, gmap=gmap, build_s=build_s)
    write_table(table, run.group_file(group))
    with atomic_path(_identity_file(run, group)) as tmp:
        tmp.write_text(json.dumps({"identity": group.identity(), "rows": len(table), "columns": RAW_COLUMNS}))


def _chunks(run: DatasetRun, group: RunGroup, width: int) -> tuple[tuple, list[tuple]]:
    """The group's trials and their chunks of ``(index, trial)``, about four per worker."""
    trials = group_trials(run, group)
    indexed = tuple(enumerate(trials))
    size = max(4, math.ceil(len(indexed) / (4 * width)))
    return trials, [indexed[i:i + size] for i in range(0, len(indexed), size)]


def failure_reason(exc: BaseException) -> str:
    """One line saying what went wrong in a task (the error, and where when the task noted it)."""
    text = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".rstrip(": ")
    notes = getattr(exc, "__notes__", None)
    return (f"{text} ({notes[0]})" if notes else text)[:300]


def _refuse(members: list[tuple[DatasetRun, RunGroup]], reason: str) -> None:
    """Record that the method of ``members`` cannot map their survey: a dash in the tables, not a stop."""
    for run, group in members:
        run.failures[group.method.label] = reason
        print(f"groundmap: {group.method.label} cannot map {run.spec.name}: {reason}", file=sys.stderr)


def _execute(pending: list[tuple[DatasetRun, RunGroup]], *, workers, scheduler, force, progress,
             keep_going: bool = False) -> None:
    """Build every pending group's map and locate its trials, pipelined over the pool.

    Groups whose map is the same (a method's locate variants) share one build.
    All builds are submitted first; when one finishes, the trials of every
    group on that map are submitted in chunks, and when a group's last chunk
    returns, the group is finished (:func:`_finish_group`). With
    ``keep_going``, a task that raises fails its groups only (a build, every
    group on its map): the reason goes to ``run.failures``, those groups'
    other tasks are dropped, the rest runs on. A build the method refuses
    (:func:`bench._worker.build_map`) is recorded the same way, always.
    """
    on_map: dict[Path, list[tuple[DatasetRun, RunGroup]]] = defaultdict(list)
    for run, group in pending:
        on_map[run.map_file(group)].append((run, group))
    with task_pool(workers, scheduler) as pool, \
            tqdm(total=len(on_map), desc="building maps", unit="map", file=sys.stderr, position=0,
                 disable=not progress) as maps_bar, \
            tqdm(total=0, desc="locating", unit="trial", file=sys.stderr, position=1,
                 disable=not progress) as trials_bar:
        # each task: (kind, map path, the (run, group) pairs it serves)
        tasks = {pool.submit(worker.build_map, members[0][1], str(path), reuse=not force,
                             threads=pool.threads): ("build", path, members) for path, members in on_map.items()}
        build_s, remaining, collected, trials_of = {}, {}, defaultdict(list), {}
        while tasks:
            for future in pool.first_done(list(tasks)):
                kind, path, members = tasks.pop(future)
                members = [(run, group) for run, group in members if group.method.label not in run.failures]
                if not members:
                    continue
                if keep_going and future.exception() is not None:
                    reason = failure_reason(future.exception())
                    for run, group in members:
                        run.failures[group.method.label] = reason
                        print(f"groundmap: {group.name} failed, kept going: {reason}", file=sys.stderr)
                        collected.pop(group.name, None)
                    failed = {id(group) for _, group in members}
                    for other in [f for f, (_, _, served) in tasks.items() if any(id(g) in failed for _, g in served)]:
                        other.cancel()
                    continue
                if kind == "build":
                    _, seconds, refusal = future.result()
                    maps_bar.update()
                    if refusal is not None:
                        _refuse(members, refusal)
                        continue
                    for run, group in members:
                        name = group.name
                        build_s[name] = seconds
                        trials_of[name], parts = _chunks(run, group, pool.width)
                        remaining[name] = len(parts)
                        trials_bar.total += len(trials_of[name])
                        trials_bar.refresh()
                        tasks.update({pool.submit(worker.locate_chunk, group, str(path), part, pool.threads):
                                      ("locate", path, [(run, group)]) for part in parts})
                        if not parts:   # a group without trials is finished at once
                            _finish_group(run, group, trials_of[name], [], seconds)
                    continue
                (run, group), = members
                rows = future.result()[1]
                collected[group.name] += rows
                trials_bar.update(len(rows))
                remaining[group.name] -= 1
                if remaining[group.name] == 0:   # the group's last chunk returned
                    _finish_group(run, group, trials_of[group.name], collected.pop(group.name, []),
                                  build_s[group.name])


def assemble(run: DatasetRun, groups: list[RunGroup], tolerance_mm: float) -> pd.DataFrame:
    """Re-assemble ``trials.csv`` of one dataset from its group files, atomically, and write what
    each group's map cost beside it (``maps.csv``, :mod:`bench._map_costs`)."""
    tables = [read_table(run.group_file(g)) for g in groups]
    rows = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=RAW_COLUMNS)
    table = with_correct(rows, tolerance_mm, run.copies)
    write_table(table, run.trials_file())
    write_map_costs(run.folder, [map_row(run.map_file(g), run.spec.name, g.method.label) for g in groups])
    return table


def check_out(matrix: Matrix, out: Path) -> None:
    """Refuse an output folder that is one of the sessions, and a matrix that cannot run (unknown
    names, config keys and recipes), before any work."""
    for spec in matrix.datasets:
        for session in spec.paths():
            if same_file(out, session):
                raise UserError(f"--out {out}: is the session {session}; write the run into another folder "
                                "(even --force never replaces an input)")
    check_runnable(matrix)


def run_matrix(matrix: Matrix, out, *, workers: int | None = None, scheduler: str | None = None,
               force: bool = False, progress: bool = True,
               keep_going: bool = False) -> list[tuple[DatasetRun, pd.DataFrame]]:
    """Run every group of ``matrix`` into ``out``; return each dataset's run and trial table.

    Parameters
    ----------
    matrix : Matrix
        What to run (see :mod:`bench._matrix`).
    out : path-like
        Output folder; one dataset writes into it, several into ``out/<dataset>``.
    workers : int, optional
        Local worker processes (default: the CPU count). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``); its workers must see the same paths.
    force : bool
        Redo finished groups (and rebuild their maps).
    progress : bool
        Show progress bars on stderr.
    keep_going : bool
        A group whose map build or locates raise is left out (its reason in
        ``run.failures``) instead of stopping the run.
    """
    out = Path(out)
    check_out(matrix, out)
    with run_lock(out):
        for spec in matrix.datasets:
            ensure_recorded(spec, progress=progress)
        runs = [prepare(spec, output_folder(out, spec, matrix), matrix) for spec in matrix.datasets]
        by_dataset = {run.spec.name: run for run in runs}
        for run in runs:
            make_scratch_folder(run.folder / "maps")
            make_scratch_folder(run.folder / "groups")
        groups = matrix.groups()
        pending = [(by_dataset[g.dataset.name], g) for g in groups
                   if force or not is_finished(by_dataset[g.dataset.name], g)]
        skipped = [g.name for g in groups if all(g is not p[1] for p in pending)]
        if skipped:
            print(f"groundmap: {len(skipped)} finished group(s) kept (--force redoes them): "
                  f"{', '.join(skipped)}", file=sys.stderr)
        if pending:
            _execute(pending, workers=workers, scheduler=scheduler, force=force, progress=progress,
                     keep_going=keep_going)
        for run in runs:
            find_copies(run)
        return [(run, assemble(run, [g for g in groups if g.dataset.name == run.spec.name
                                     and g.method.label not in run.failures], matrix.tolerance_mm))
                for run in runs]
