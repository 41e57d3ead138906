"""Thread caps and worker processes on this machine, for locating, the bench and map building.

One place decides how many cores a process may use, how many threads its
large FFTs and OpenCV take, and how a local process pool starts and stops,
so the bench's workers and a map build's calibration workers never
oversubscribe the cores.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal

import cv2

#: Whether this process's own work may start worker processes (see :func:`allow_worker_processes`).
_workers_allowed = False


def allow_worker_processes(allowed: bool = True) -> None:
    """Let this process's own work (a map build's calibration) start worker processes.

    The ``groundmap`` commands allow it. A library caller has to ask, because
    spawned workers import the caller's main module again: a script without
    an ``if __name__ == "__main__":`` guard would run itself once more in
    each of them.
    """
    global _workers_allowed
    _workers_allowed = bool(allowed)


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity, not the machine's count)."""
    return len(os.sched_getaffinity(0))


def thread_budget() -> int:
    """Threads this process's own work may keep busy: every usable core, or the share that
    :func:`methods.core.scores.set_fft_threads` gave a bench worker."""
    cap = fft_threads()
    return usable_cores() if cap < 1 else min(cap, usable_cores())


def core_budget() -> int:
    """Cores this process's own work may use in worker processes: :func:`thread_budget` once
    :func:`allow_worker_processes` was called, else 1."""
    return thread_budget() if _workers_allowed else 1


def _quiet_worker(initializer, initargs) -> None:
    # Ctrl-C reaches the whole process group: the parent stops the workers, they need not report it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


@contextlib.contextmanager
def process_pool(count: int, *, initializer=None, initargs=(), stop_at_exit: bool = False):
    """A ``concurrent.futures`` pool of ``count`` fresh (spawned) processes.

    The standard library's pool, not loky's: loky restarts a worker whose
    memory grew by 300 MB, which the maps a worker keeps on purpose do, and
    the restarted worker reads them again. On an error or Ctrl-C in the
    block, running tasks are stopped at once instead of waited for; with
    ``stop_at_exit`` also at the block's normal end (workers whose results
    are no longer wanted, some perhaps still starting).
    """
    executor = concurrent.futures.ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("spawn"),
                                                      initializer=_quiet_worker,
                                                      initargs=(initializer, initargs))
    try:
        yield executor
        if stop_at_exit:
            _stop(executor)
    except BaseException:
        _stop(executor)
        raise
    finally:
        executor.shutdown(wait=True, cancel_futures=True)


def _stop(executor: concurrent.futures.ProcessPoolExecutor) -> None:
    for process in list(executor._processes.values()):   # private, but the only way to stop them now
        process.terminate()


#: Threads a large FFT may use (-1: every core); see :func:`set_fft_threads`.
_fft_threads = -1


def set_fft_threads(threads: int) -> None:
    """Cap the threads of large FFTs, so parallel worker processes do not oversubscribe the cores."""
    global _fft_threads
    _fft_threads = int(threads)


def fft_threads() -> int:
    """The cap of :func:`set_fft_threads` (-1: none)."""
    return _fft_threads


@contextlib.contextmanager
def one_opencv_thread():
    """Run OpenCV single-threaded inside the block (the previous thread count is restored).

    A locate calls OpenCV on small images (filters of a query, DFTs of a few
    hundred pixels a side), where handing work to a thread pool brings
    nothing and keeps the other cores busy (``test_robust_tracking_locate``
    of ``tests/benchmarks`` times a tracking locate both ways).
    The count is process-wide: wrap a loop of locates, not each call.
    """
    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(previous)
