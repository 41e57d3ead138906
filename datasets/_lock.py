"""One writer per output: a lock file beside it holding the owner's pid.

Two commands writing one file at once interleave their bytes (a corrupt
MCAP) or race their renames (a map from one run, its preview from the
other). Every writing command takes the lock of each output before it works,
so a second writer is refused at once, in one line naming the first's pid.

The lock is published with ``os.link`` of a fully written temporary file, so
it appears atomically with its content (no half-written lock). A lock whose
pid is no longer running (the writer was killed) is taken over with a
message. The locks a command holds are released when it ends
(:func:`release_claims`, also at interpreter exit).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import socket
import sys
import tempfile
from pathlib import Path

from ..errors import UserError


def lock_path(out: str | os.PathLike) -> Path:
    """The lock file of the output ``out``: ``.NAME.lock`` beside it."""
    out = Path(os.path.abspath(out))
    return out.with_name(f".{out.name}.lock")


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


def _mine() -> tuple[int, str]:
    return os.getpid(), socket.gethostname()


def _publish(path: Path) -> bool:
    """Create the lock with our pid; False when a lock already exists."""
    fd, tmp = tempfile.mkstemp(prefix=f"{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write("%d %s\n" % _mine())
        os.link(tmp, path)
        return True
    except FileExistsError:
        return False
    finally:
        os.unlink(tmp)


def acquire(path: str | os.PathLike, *, what: str, name: str, option: str = "--out") -> bool:
    """Take the lock file ``path`` for the output ``name``; False when this process holds it already.

    Parameters
    ----------
    path : path-like
        The lock file (its folder is created when missing).
    what : str
        The kind of writer, for the refusal ("groundmap bench").
    name : str
        The output, as the user named it.
    option : str
        The option that named it, for the advice.

    Raises
    ------
    UserError
        Another live process holds the lock, or the folder cannot be written.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if _publish(path):
            return True
    except OSError as exc:
        reason = "a folder on its path is a file" if isinstance(exc, (FileExistsError, NotADirectoryError)) \
            else exc.strerror
        raise UserError(f"{name}: cannot write here ({reason}); choose a folder you can write to "
                        f"for {option}") from exc
    holder = _holder(path)
    if holder == _mine():
        return False
    if holder is not None and (holder[1] != socket.gethostname() or _pid_running(holder[0])):
        raise UserError(f"{name}: another {what} (pid {holder[0]} on {holder[1]}) is writing it; wait for it to "
                        f"finish or choose another {option} (if it is surely gone, delete {path})")
    who = f"pid {holder[0]}" if holder else "an unreadable owner"
    print(f"groundmap: taking over the stale lock of {who} (no longer running) on {name}", file=sys.stderr)
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    if not _publish(path):
        raise UserError(f"{name}: another {what} took its lock just now; choose another {option}")
    return True


def release(path: str | os.PathLike) -> None:
    """Remove the lock file ``path`` if this process holds it."""
    path = Path(path)
    if _holder(path) == _mine():
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


#: Locks taken by :func:`claim` in this process, with the folders created for them.
_CLAIMS: dict[Path, list[Path]] = {}


def claim(out: str | os.PathLike, *, name: str, option: str = "--out") -> Path:
    """Hold the lock of the output ``out`` until :func:`release_claims` (the end of the command).

    A folder created to hold the lock is removed again at release when
    nothing was written into it, so a refused command leaves no trace.

    Returns
    -------
    Path
        The lock file.
    """
    out = Path(out)
    path = lock_path(out)
    if path in _CLAIMS:
        return path
    created, parent = [], path.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    if acquire(path, what="groundmap command", name=name, option=option):
        _CLAIMS[path] = created
    return path


def release_claims() -> None:
    """Release every lock :func:`claim` took, and remove the folders it made that stayed empty."""
    while _CLAIMS:
        path, created = _CLAIMS.popitem()
        release(path)
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()


atexit.register(release_claims)
