"""The work that runs in worker processes (local or Dask): build a map, locate a chunk of trials.

Tasks receive frozen definitions and file paths, never live objects, so the
same tasks run on a local process pool and on a Dask cluster (whose workers
must see the same paths). Each process keeps the sessions, maps and method
instances it has loaded, so a map is read (and its per-process precomputations
made) once per worker, not once per query.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import time

from ..errors import UserError
from ..methods._map import GroundMap
from ..methods.core._stopwatch import decision_seconds
from ._matrix import MethodSpec, RunGroup, Trial
from ._trials import error_row, estimate_row


def _stamp(path: str) -> tuple[int, int]:
    stat = os.stat(path)
    return stat.st_size, stat.st_mtime_ns


@functools.lru_cache(maxsize=6)
def _cached_session(path: str, mm_per_px: float | None, stamp: tuple[int, int]):
    from ..datasets import read_session

    return read_session(path, mm_per_px=mm_per_px)


def load_session(path: str, mm_per_px: float | None = None):
    """Read a session once per process (again only when the file changed)."""
    return _cached_session(str(path), mm_per_px, _stamp(str(path)))


@functools.lru_cache(maxsize=2)
def _cached_map(path: str, stamp: tuple[int, int]) -> GroundMap:
    return GroundMap.load(path)


def load_map(path: str) -> GroundMap:
    """Load a map once per process; keeps the two most recent (a group's chunks arrive together)."""
    return _cached_map(str(path), _stamp(str(path)))


@functools.lru_cache(maxsize=32)
def _method(spec: MethodSpec):
    return spec.instantiate()


def map_digest(group: RunGroup) -> str:
    """Short hash of :meth:`RunGroup.map_identity`: names the group's map file and is stored in it
    to recognise it on resume."""
    return hashlib.sha1(group.map_identity().encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _limit_threads(threads: int | None) -> None:
    """Give each worker its share of the cores, so parallel workers do not oversubscribe them."""
    if threads is not None:
        from .._parallel import limit_threads

        limit_threads(threads)


def build_map(group: RunGroup, map_path: str, *, reuse: bool = True,
              threads: int | None = None) -> tuple[str, float, str | None]:
    """Build the group's map and save it to ``map_path``.

    Returns the group name, the build seconds and ``None``; or, when the
    method refuses the survey (a ``UserError`` from ``build_map``, e.g. a grid
    method given a free path), the name, NaN and the method's one-line
    reason, so that the method is a dash in the tables instead of stopping
    the run. With ``reuse``, a map already at ``map_path`` built for the same
    map identity (an interrupted run, or another locate variant of the
    method) is kept and its recorded build time returned.
    """
    _limit_threads(threads)
    digest = map_digest(group)
    if reuse and os.path.exists(map_path):
        try:
            bench_meta = load_map(map_path).meta.get("bench", {})
        except UserError:  # a damaged leftover is simply rebuilt
            bench_meta = {}
        if bench_meta.get("identity") == digest:
            return group.name, float(bench_meta["build_s"]), None
    survey = load_session(group.dataset.survey, group.dataset.mm_per_px)
    start = time.perf_counter()
    try:
        gmap = _method(group.method).build_map(survey)
    except UserError as exc:
        reason = " ".join(str(exc).split())
        prefix = f"{group.method.method}: "
        return group.name, math.nan, reason[len(prefix):] if reason.startswith(prefix) else reason
    build_s = time.perf_counter() - start
    gmap.meta = {**gmap.meta, "bench": {"identity": digest, "build_s": build_s}}
    gmap.save(map_path)
    return group.name, build_s, None


def locate_chunk(group: RunGroup, map_path: str, trials: tuple[tuple[int, Trial], ...],
                 threads: int | None = None) -> tuple[str, list[tuple]]:
    """Locate every ``(index, trial)`` of a chunk; return the group name and one row per trial.

    A row is :func:`bench._trials.estimate_row` of the estimate (its best
    place whatever the verdict), or :func:`bench._trials.error_row` when the
    locate failed; ``locate_ms`` times ``Method.locate`` alone, ``decide_ms`` the part of it
    the located decision took (:mod:`methods.core._stopwatch`; 0 for a method that times none).
    """
    _limit_threads(threads)
    method = _method(group.method)
    gmap = load_map(map_path)
    paths = group.dataset.set_paths()
    rows = []
    for index, trial in trials:
        image = trial.cut.apply(load_session(paths[trial.set], group.dataset.mm_per_px).frames[trial.query].image)
        rows.append(_trial_row(method, gmap, image, index))
    return group.name, rows


def _trial_row(method, gmap: GroundMap, image, index: int) -> tuple:
    """One trial's row; a locate that raises, or answers a place or score that is not a number, is that
    trial's error (:func:`bench._trials.error_row`): a plugin's bug never stops the run."""
    decided, start = decision_seconds(), time.perf_counter()
    try:
        est = method.locate(gmap, image)
        row = estimate_row(index, est, (time.perf_counter() - start) * 1000.0,
                           (decision_seconds() - decided) * 1000.0)
    except Exception:
        return error_row(index, (time.perf_counter() - start) * 1000.0)
    return row if all(map(math.isfinite, row[1:5])) else error_row(index, row[-1])
