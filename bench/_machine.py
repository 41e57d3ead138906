"""What a measurement ran on, and how much memory it took: shared by every speed report.

:func:`machine` names the machine and how busy it was; :func:`tree_rss_mb`
sums the resident memory of a process and its descendants, which
:class:`PeakMemory` (this process, per phase and with its workers) and
``groundmap speed --large`` (a child process) sample for their peaks.
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
import resource
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import psutil
import scipy

#: How often (s) :class:`PeakMemory` sums the resident memory of this process and its workers.
MEMORY_SAMPLE_S = 0.02
#: How often (s) it lists them anew: a worker counts from at most this long after it starts (a
#: worker lives for seconds; starting alone takes 1.5–2 s here).
MEMORY_LIST_S = 0.5


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    """What the numbers were measured on, and how busy it was (1-minute load average at the start)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:   # not on Linux
        cores = os.cpu_count()
    return {"cpus": os.cpu_count(), "usable_cpus": cores, "cpu_model": cpu_model(),
            "load_average": round(os.getloadavg()[0], 2), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "opencv": cv2.__version__}


def tree_rss_mb(processes: list[psutil.Process]) -> float:
    """Resident memory of ``processes`` summed, MB (one that has ended since it was listed counts 0)."""
    total = 0
    for process in processes:
        with contextlib.suppress(psutil.Error):
            total += process.memory_info().rss
    return total / 2 ** 20


def with_descendants(process: psutil.Process) -> list[psutil.Process]:
    """``process`` and all its descendants (just ``process`` when they cannot be listed)."""
    with contextlib.suppress(psutil.Error):
        return [process, *process.children(recursive=True)]
    return [process]


class PeakMemory:
    """Peak resident memory per phase of the run, and over the whole run with its worker processes.

    This process's own peak is its ``ru_maxrss``; Linux lets a process
    restart that high-water mark (``/proc/self/clear_refs``, value 5), so
    each method's peak is its own (elsewhere a phase's peak is the process's
    peak so far). Worker processes (a map build's calibration workers, the
    tracker's search workers) cannot be read that way: a spawned child's
    ``ru_maxrss`` starts at its parent's size when it was forked. So a
    thread sums the resident memory of this process and all its descendants
    every :data:`MEMORY_SAMPLE_S` (psutil; the descendants listed every
    :data:`MEMORY_LIST_S`) and keeps the largest sum, the run's peak (a
    spike shorter than the interval can be missed). Use as a
    context manager, which starts and stops the thread.
    """

    def __init__(self):
        self.overall_mb = 0.0
        self.tree_mb = 0.0
        self._stop = threading.Event()
        self._sampler = threading.Thread(target=self._sample, name="peak-memory", daemon=True)
        self.restart()

    def __enter__(self) -> "PeakMemory":
        self._sampler.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._sampler.join()

    def _sample(self) -> None:
        me = psutil.Process()
        processes, listed = [me], -math.inf
        while not self._stop.wait(MEMORY_SAMPLE_S):
            # listing the descendants scans every process of the machine (~0.6 ms): not every sample
            if time.monotonic() - listed >= MEMORY_LIST_S:
                processes, listed = with_descendants(me), time.monotonic()
            self.tree_mb = max(self.tree_mb, tree_rss_mb(processes))

    @staticmethod
    def _now_mb() -> float:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # KiB on Linux

    def restart(self) -> None:
        """Begin a new phase (the peak so far counts towards :attr:`overall_mb`)."""
        self.peak_mb()
        try:
            Path("/proc/self/clear_refs").write_text("5")
        except OSError:
            pass

    def peak_mb(self) -> float:
        """Peak of the current phase, MB."""
        value = self._now_mb()
        self.overall_mb = max(self.overall_mb, value)
        return value

    @property
    def total_mb(self) -> float:
        """Peak of the run, worker processes included: the sampled sum, at least this process's peak."""
        return max(self.tree_mb, self.overall_mb)
