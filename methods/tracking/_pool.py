"""Whole-map searches of ``groundmap track`` in worker processes, started before their frame's turn.

A whole-map locate depends on its frame alone, and the tracker can tell
before the frame in front of one is answered that this one will be searched
in the whole map (:meth:`methods.tracking._tracker.Tracker.expects_global`: the motion was
too erratic for a tracking window). :func:`methods.tracking._run.run_track` sends such
frames here as it reads them, so that on a path the tracker cannot predict
every core searches, while the main process answers the frames in order and
writes them. The answers are those one process gives: a frame is answered by
the same ``locate`` call, and a search the tracker turns out not to need is
dropped.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import queue
import time

import numpy as np

from ..._parallel import limit_threads, process_pool
from ...errors import UserError
from .. import Estimate, GroundMap, Method

#: How long starting the workers may take (s) before it counts as failed.
START_TIMEOUT_S = 300.0

_WORKER: dict = {}   # in a search worker: the method and the map


def _start_worker(method: Method, gmap: GroundMap | str, started) -> None:
    """Set up a search worker: one thread, the map (read here when given as a path), its caches
    built by a first search, then report."""
    limit_threads(1)
    if not isinstance(gmap, GroundMap):
        gmap = GroundMap.load(gmap)
    _WORKER.update(method=method, gmap=gmap)
    h, w = gmap.frame_size
    method.locate(gmap, np.ascontiguousarray(gmap.gray[:h, :w]))
    started.put(os.getpid())


def _locate(image: np.ndarray) -> tuple[Estimate, float]:
    """The whole-map answer for one frame and the seconds it took."""
    start = time.perf_counter()
    estimate = _WORKER["method"].locate(_WORKER["gmap"], image)
    return estimate, time.perf_counter() - start


class GlobalSearches:
    """A pool of processes that locate frames in the whole map (use as a context manager).

    Parameters
    ----------
    method, gmap
        What the tracker locates with (each worker gets a copy).
    workers : int
        Number of worker processes (at least 1).
    map_path : path-like, optional
        The file ``gmap`` was read from: each worker reads it itself.
        Otherwise the map is sent to each worker as it starts, which holds
        this process up while the worker imports what unpickling it needs.

    Notes
    -----
    Workers start in the background (1.5–2 s each on the project's machine,
    ``groundmap speed``'s ``workers_start_s``: imports, the map, the
    searcher's caches); :attr:`ready` says whether one has, and
    :meth:`wait_started` waits for all of them, for a measurement of the
    sustained rate.
    """

    def __init__(self, method: Method, gmap: GroundMap, workers: int, *, map_path=None):
        if workers < 1:
            raise UserError(f"--workers {workers}: need at least 1 search worker")
        self.workers = int(workers)
        self._method, self._gmap = method, (gmap if map_path is None else str(map_path))
        self._started = multiprocessing.get_context("spawn").Queue()
        self._running = 0
        #: Frames sent to the workers so far.
        self.submitted = 0
        self._stack = contextlib.ExitStack()
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._probes: list[concurrent.futures.Future] = []

    def __enter__(self) -> "GlobalSearches":
        # at the end no search is wanted any more: the workers are stopped, not waited for (one may
        # still be starting on a short session)
        self._pool = self._stack.enter_context(process_pool(
            self.workers, initializer=_start_worker, initargs=(self._method, self._gmap, self._started),
            stop_at_exit=True))
        # the pool starts a process per task submitted while none is idle: one no-op each starts them all
        self._probes = [self._pool.submit(int, 0) for _ in range(self.workers)]
        return self

    def __exit__(self, *exc) -> bool:
        return self._stack.__exit__(*exc)

    @property
    def ready(self) -> bool:
        """Whether at least one worker has started (non-blocking)."""
        with contextlib.suppress(queue.Empty):
            while self._running < self.workers:
                self._started.get_nowait()
                self._running += 1
        return self._running > 0

    def wait_started(self, timeout_s: float = START_TIMEOUT_S) -> None:
        """Block until every worker has started.

        Raises
        ------
        RuntimeError
            A worker did not start within ``timeout_s``.
        concurrent.futures.process.BrokenProcessPool
            A worker failed while starting.
        """
        deadline = time.monotonic() + timeout_s
        while self._running < self.workers:
            for probe in self._probes:
                if probe.done() and probe.exception() is not None:
                    raise probe.exception()
            if time.monotonic() > deadline:
                raise RuntimeError(f"only {self._running} of {self.workers} search workers started "
                                   f"within {timeout_s:g} s")
            with contextlib.suppress(queue.Empty):
                self._started.get(timeout=0.05)
                self._running += 1

    def submit(self, image: np.ndarray) -> concurrent.futures.Future:
        """Start locating ``image`` in the whole map; the future gives ``(Estimate, seconds)``."""
        self.submitted += 1
        return self._pool.submit(_locate, image)
