"""Atomic file writes: a temporary file beside the target, then a rename.

A killed process or a full disk leaves either the old file whole or the new
one complete, never a half-written file under the real name.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

from .errors import UserError


def _umask() -> int:
    """The process umask (mkstemp creates 0600 files; the final file should get the usual mode)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : path-like
        The final file name. Its folder is created if missing.

    Raises
    ------
    UserError
        When the folder is not writable or the disk is full; the old file is
        left untouched.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise UserError(f"{path}: cannot write here ({exc.strerror}); choose a writable folder") from exc
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        reason = "the disk is full" if exc.errno == errno.ENOSPC else exc.strerror
        raise UserError(f"{path}: write failed ({reason}); the previous file, if any, is unchanged") from exc
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
