"""Futures on local worker processes or a Dask cluster: submit tasks, take them as they finish.

The runner pipelines the matrix with it: the trials of a group are submitted
the moment its map is built, so no worker waits for the slowest build before
it starts locating. (With a barrier between building and locating, one of
the two workers sat idle for about 30 s of the default matrix while the other
built the slowest map.)
"""

from __future__ import annotations

import concurrent.futures
import contextlib
from dataclasses import dataclass
from typing import Callable

from ..errors import UserError
from ..methods.core._threads import process_pool, usable_cores

SCHEDULER_TIMEOUT = "10s"   # how long to try reaching a Dask scheduler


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

    One worker runs the tasks in this process, in the order submitted;
    more run in spawned processes (:func:`methods.core.threads.process_pool`).
    """
    if scheduler:
        try:
            from distributed import Client, wait

            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise UserError(f"--scheduler {scheduler}: cannot connect ({exc}); start the scheduler "
                            "or check the address (tcp://HOST:PORT)") from exc
        with client:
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
