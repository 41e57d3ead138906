"""One benchmark run per output folder: a lock file holding the owner's pid.

The lock is published with ``os.link`` of a fully written temporary file, so
it appears atomically with its content (no half-written lock). A lock whose
pid is no longer running (the run was killed) is taken over with a message.
"""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import tempfile
from pathlib import Path

from groundmap.datasets.errors import UserError

LOCK_NAME = ".bench.lock"


def _pid_running(pid: int) -> bool:
    """Whether ``pid`` is a live (not zombie) process on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rpartition(")")[2].split()[0] != "Z"


def _holder(path: Path) -> tuple[int, str] | None:
    """``(pid, host)`` written in the lock, or None when it cannot be read."""
    try:
        pid, host = path.read_text().split()[:2]
        return int(pid), host
    except (OSError, ValueError):
        return None


def _publish(path: Path) -> bool:
    """Create the lock with our pid; False when a lock already exists."""
    fd, tmp = tempfile.mkstemp(prefix=".bench.lock.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()} {socket.gethostname()}\n")
        os.link(tmp, path)
        return True
    except FileExistsError:
        return False
    finally:
        os.unlink(tmp)


@contextlib.contextmanager
def run_lock(folder: str | os.PathLike):
    """Hold ``folder/.bench.lock`` for the duration of the block.

    Raises
    ------
    UserError
        When another live run holds the lock.
    """
    folder = Path(folder)
    path = folder / LOCK_NAME
    try:
        folder.mkdir(parents=True, exist_ok=True)
        acquired = _publish(path)
    except OSError as exc:
        raise UserError(f"{folder}: cannot write the output folder ({exc.strerror}); choose another --out") from exc
    if not acquired:
        holder = _holder(path)
        here = socket.gethostname()
        if holder is not None and (holder[1] != here or _pid_running(holder[0])):
            raise UserError(f"{folder}: another groundmap bench (pid {holder[0]} on {holder[1]}) is writing "
                            f"here; wait for it to finish or choose another --out (if it is surely gone, "
                            f"delete {path})")
        who = f"pid {holder[0]}" if holder else "an unreadable owner"
        print(f"groundmap: taking over the stale lock of {who} (no longer running) in {folder}", file=sys.stderr)
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        if not _publish(path):
            raise UserError(f"{folder}: another groundmap bench took the lock just now; choose another --out")
    try:
        yield path
    finally:
        if _holder(path) == (os.getpid(), socket.gethostname()):
            path.unlink()
