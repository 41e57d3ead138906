"""Atomic file writes: a temporary file beside the target, flushed to disk, then a rename.

A killed process or a full disk leaves either the old file whole or the new
one complete, never a half-written file under the real name. Inside
:func:`output_set` the renames wait for the end of the set, so the files of
one command (a map and its preview, an export folder, a synthetic dataset)
are replaced together or not at all.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import tempfile
import threading
from pathlib import Path

from ..errors import UserError


def _umask() -> int:
    """The process umask (mkstemp creates 0600 files; the final file should get the usual mode)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync(path: str | os.PathLike, directory: bool = False) -> None:
    """Flush ``path`` (a file, or a folder's entries) to the disk."""
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_failed(path: str | os.PathLike, exc: OSError) -> UserError:
    """The one-line error for an OS error while writing ``path`` (full disk, read-only, permission)."""
    reason = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is used up",
              errno.EROFS: "the file system is read-only"}.get(exc.errno, exc.strerror or str(exc))
    return UserError(f"{path}: write failed ({reason}); the previous file, if any, is unchanged and nothing "
                     "partial is left")


class _Set:
    """The temporary files of an :func:`output_set`, waiting to be renamed into place."""

    def __init__(self):
        self.pending: list[tuple[Path, Path]] = []
        self.created: list[Path] = []


_SETS: list[_Set] = []


def _made_folders(folder: Path) -> list[Path]:
    """Create ``folder`` (and parents); return the folders that did not exist, deepest first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for made in reversed(missing):
        made.mkdir(exist_ok=True)
    return missing


def _discard(tmp: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(tmp)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; flush it and rename it onto ``path`` on success.

    Inside :func:`output_set` the rename waits for the end of the set.

    Parameters
    ----------
    path : path-like
        The final file name. Its folder is created if missing.

    Raises
    ------
    UserError
        When the folder is not writable or the disk is full; the old file is
        left untouched and the temporary file removed.
    """
    path = Path(path)
    current = _SETS[-1] if _SETS else None
    try:
        made = _made_folders(path.parent)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise UserError(f"{path}: cannot write here ({exc.strerror}); choose a writable folder") from exc
    if current is not None:
        current.created.extend(made)
    tmp = Path(tmp)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        _fsync(tmp)
        if current is not None:
            current.pending.append((tmp, path))
            return
        os.replace(tmp, path)
        _fsync(path.parent, directory=True)
    except OSError as exc:
        _discard(tmp)
        raise write_failed(path, exc) from exc
    except UserError as exc:   # a writer that named the OS error on the temporary file: name the real one
        _discard(tmp)
        if isinstance(exc.__cause__, OSError):
            raise write_failed(path, exc.__cause__) from exc
        raise
    except BaseException:
        _discard(tmp)
        raise


@contextlib.contextmanager
def interrupts_deferred():
    """Hold Ctrl-C for the block (a frame's record, the renames that put a set in place) and deliver it
    after, so no output is left half-written; in the main thread only (where signals arrive)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, _frame: pending.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if pending:
            raise KeyboardInterrupt


@contextlib.contextmanager
def output_set():
    """Write every :func:`atomic_path` of the block, then rename them all into place at its end.

    An error or Ctrl-C in the block removes every temporary file (and the
    folders made for them that stayed empty): the old files stay as they
    were, no new one appears.
    """
    current = _Set()
    _SETS.append(current)
    try:
        yield current
    except BaseException:
        for tmp, _ in current.pending:
            _discard(tmp)
        for folder in current.created:
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
    finally:
        _SETS.remove(current)
    with interrupts_deferred():
        for tmp, path in current.pending:
            os.replace(tmp, path)
        for folder in {path.parent for _, path in current.pending}:
            _fsync(folder, directory=True)
