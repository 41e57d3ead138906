"""Give memory a build stage freed back to the system.

glibc keeps freed heap memory for the process to reuse, and with threads it
keeps it in one arena per thread: a map build's stages free hundreds of MB
(the frames of the pair registrations, the warped frames of the mosaic)
that the next stage does not reuse, so the process's resident size only
grows. On the 10 m × 10 m floor, trimming after each stage lowered the
build's peak from 1.45 GB to 1.09 GB (the survey's decoded frames, 0.7 GB,
included).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools


@functools.cache
def _trim():
    """glibc's ``malloc_trim``, or None where there is none (macOS, Windows, musl)."""
    with contextlib.suppress(OSError, AttributeError, TypeError):
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    return None


def return_freed_memory() -> None:
    """Hand the heap's free memory back to the system (``malloc_trim(0)``); nothing where it is not glibc."""
    trim = _trim()
    if trim is not None:
        trim(0)
