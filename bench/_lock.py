"""One benchmark run per output folder: the lock file ``DIR/.bench.lock`` holding the owner's pid.

The lock itself is :mod:`datasets._lock`'s, the one every writing command takes.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from ..datasets._lock import acquire, release

LOCK_NAME = ".bench.lock"


@contextlib.contextmanager
def run_lock(folder: str | os.PathLike):
    """Hold ``folder/.bench.lock`` for the duration of the block.

    Raises
    ------
    UserError
        When another live run holds the lock, or the folder cannot be written.
    """
    path = Path(folder) / LOCK_NAME
    mine = acquire(path, what="groundmap bench", name=str(folder))
    try:
        yield path
    finally:
        if mine:
            release(path)
