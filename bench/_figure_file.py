"""Writing a matplotlib figure to a PNG file, as every picture of the harness is written.

One home for it, so that the run's pictures (:mod:`bench.plots`) and the
suite's (:mod:`bench.suite_plots`) share it without importing each other.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..datasets._atomic import atomic_path  # noqa: E402


def save_figure(fig, path: Path) -> None:
    """Write ``fig`` to ``path`` as PNG (whole or not at all: a reader never sees half a file) and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100)
    plt.close(fig)
