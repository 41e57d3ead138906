"""How long the located decision takes, apart from the search it decides on.

The decision (reading the evidence off a search's surface, the few rivals
read again at full resolution included, and asking the located rule) is
timed under :func:`deciding` and summed per process; ``groundmap speed``
reads :func:`decision_seconds` before and after each locate, so that search
(everything else) and decision are reported apart per path. A block inside
another counts once (the outer one holds it).
"""

from __future__ import annotations

import contextlib
import threading
import time

_TOTAL = [0.0]
_DEPTH = threading.local()


@contextlib.contextmanager
def deciding():
    """Count the time inside the block as decision time."""
    depth = getattr(_DEPTH, "value", 0)
    _DEPTH.value = depth + 1
    start = time.perf_counter()
    try:
        yield
    finally:
        _DEPTH.value = depth
        if depth == 0:
            _TOTAL[0] += time.perf_counter() - start


def decision_seconds() -> float:
    """Decision seconds summed so far in this process."""
    return _TOTAL[0]
