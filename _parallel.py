"""Where work runs: thread caps, local worker processes and a Dask cluster, decided in one place.

How many cores a process may use, how many threads its large FFTs and
OpenCV take, how a local process pool starts and stops and how a Dask
scheduler is reached: the bench's workers, a map build's calibration
workers, the tracker's search workers and a mosaic's pair registrations
all go through here, so they never oversubscribe the cores and an
unreachable scheduler is the same one-line error everywhere.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
from dataclasses import dataclass
from typing import Callable

import cv2

from .errors import UserError

#: How long to try reaching a Dask scheduler.
SCHEDULER_TIMEOUT = "10s"

#: Whether this process's own work may start worker processes (see :func:`allow_worker_processes`).
_workers_allowed = False

#: Threads a large FFT may use (-1: every core); see :func:`set_fft_threads`.
_fft_threads = -1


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
    :func:`set_fft_threads` gave a worker."""
    cap = fft_threads()
    return usable_cores() if cap < 1 else min(cap, usable_cores())


def core_budget() -> int:
    """Cores this process's own work may use in worker processes: :func:`thread_budget` once
    :func:`allow_worker_processes` was called, else 1."""
    return thread_budget() if _workers_allowed else 1


def set_fft_threads(threads: int) -> None:
    """Cap the threads of large FFTs, so parallel worker processes do not oversubscribe the cores."""
    global _fft_threads
    _fft_threads = int(threads)


def fft_threads() -> int:
    """The cap of :func:`set_fft_threads` (-1: none)."""
    return _fft_threads


def limit_threads(threads: int) -> None:
    """Give this (worker) process ``threads`` threads for OpenCV and large FFTs alike."""
    cv2.setNumThreads(threads)
    set_fft_threads(threads)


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


@contextlib.contextmanager
def scheduler_client(address: str):
    """A Dask client of the scheduler at ``address``, closed after the block.

    Raises
    ------
    UserError
        Nothing answers at ``address`` within :data:`SCHEDULER_TIMEOUT` (one line naming it).
    """
    from distributed import Client

    try:
        client = Client(address, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc}); start the scheduler or check "
                        "the address (tcp://HOST:PORT)") from exc
    with client:
        yield client


@dataclass(frozen=True)
class TaskPool:
    """Where tasks run.

    Attributes
    ----------
    submit : callable
        ``submit(fn, *args, **kwargs) -> future``.
    width : int
        How many tasks run at once.
    threads : int or None
        Threads each task may use (None: no cap), so local workers share the cores.
    first_done : callable
        ``first_done(futures) -> set``: blocks until at least one has finished, returns the finished ones.
    """

    submit: Callable
    width: int
    threads: int | None
    first_done: Callable


def _first_done_local(futures) -> set:
    return concurrent.futures.wait(futures, return_when=concurrent.futures.FIRST_COMPLETED).done


class _InProcess:
    """One worker without a pool: tasks run in this process, in the order submitted, one per
    :meth:`first_done` (so results are handled as they come, as with a pool; a debugger sees the
    tasks; plugin methods registered at run time need no import in a worker)."""

    def __init__(self):
        self._queue: list[tuple[concurrent.futures.Future, Callable, tuple, dict]] = []

    def submit(self, fn, *args, **kwargs) -> concurrent.futures.Future:
        future = concurrent.futures.Future()
        self._queue.append((future, fn, args, kwargs))
        return future

    def first_done(self, futures) -> set:
        done = {f for f in futures if f.done()}
        if done:
            return done
        while self._queue:
            future, fn, args, kwargs = self._queue.pop(0)
            if not future.set_running_or_notify_cancel():      # cancelled before it ran
                continue
            try:
                future.set_result(fn(*args, **kwargs))
            except Exception as exc:
                future.set_exception(exc)
            return {future}
        return done


@contextlib.contextmanager
def task_pool(workers: int | None, scheduler: str | None):
    """Yield a :class:`TaskPool` of ``workers`` local processes, or of the Dask cluster at ``scheduler``.

    One worker runs the tasks in this process, in the order submitted; more
    run in spawned processes (:func:`process_pool`), each with its share of
    the cores. The bench pipelines its matrix with it: a group's trials are
    submitted the moment its map is built, so no worker waits for the
    slowest build before it starts locating.
    """
    if scheduler:
        from distributed import wait

        with scheduler_client(scheduler) as client:
            width = max(1, sum(client.nthreads().values()))
            yield TaskPool(lambda fn, *args, **kwargs: client.submit(fn, *args, pure=False, **kwargs), width,
                           None, lambda futures: wait(futures, return_when="FIRST_COMPLETED").done)
        return
    cores = usable_cores()
    count = workers or cores
    if count == 1:
        here = _InProcess()
        yield TaskPool(here.submit, 1, None, here.first_done)
        return
    with process_pool(count) as executor:
        yield TaskPool(executor.submit, count, max(1, cores // count), _first_done_local)
