"""Refuse work whose memory would not fit, before any of it is done.

A typo such as ``--stops 100000`` or ``--floor-size-m 1e9`` must be one line
naming the option, not an allocation of 119 GiB, an OverflowError or a
machine swapping for an hour.
"""

from __future__ import annotations

import os

from ..errors import UserError

#: Share of the machine's memory one command may plan to use.
MEMORY_SHARE = 0.75


def physical_memory_bytes() -> int:
    """The machine's physical memory (a large default where the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):   # not POSIX
        return 64 * 2**30


def check_memory(needed_bytes: float, what: str, fix: str) -> None:
    """Refuse when ``needed_bytes`` exceeds :data:`MEMORY_SHARE` of physical memory.

    Parameters
    ----------
    needed_bytes : float
        The estimate (may be huge or infinite for absurd options).
    what : str
        What needs it, e.g. ``"a 1e+09 m floor"``.
    fix : str
        What to change, e.g. ``"use a smaller --floor-size-m"``.
    """
    budget = MEMORY_SHARE * physical_memory_bytes()
    if not needed_bytes <= budget:
        need = f"{needed_bytes / 2**30:.3g} GiB" if needed_bytes < 1e30 else "more memory than any machine has"
        raise UserError(f"{what} needs about {need}, more than this machine's "
                        f"{physical_memory_bytes() / 2**30:.0f} GiB allow; {fix}")
