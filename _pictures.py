"""Pictures for people, drawn and written one way everywhere: the marks' colours, a legend strip, whole PNG files.

The floor pictures of a synthetic dataset, a map's preview and pair graph,
the bench's figures and a tracked drive's picture all write through here, so
a reader never finds half a picture (a Ctrl-C or a full disk leaves the old
file or none) and the same kind of mark has the same colour in each.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from .datasets._atomic import atomic_path

# BGR colours of the marks
WHITE = (255, 255, 255)        # the main outline or path
LIGHT_GREY = (230, 230, 230)   # cells and views around it
GREEN = (60, 200, 60)          # right, or queries on the survey's lanes
ORANGE = (0, 160, 255)         # queries between the lanes
RED = (40, 40, 230)            # off the map, or missed
MAGENTA = (255, 0, 255)        # confidently wrong

#: Gray level of a legend strip's background.
LEGEND_GRAY = 32


def legend_strip(width: int, lines: list[tuple[str, tuple[int, int, int]]], *, line_px: int = 24,
                 font_scale: float = 0.6, left_px: int = 12) -> np.ndarray:
    """A dark BGR strip ``width`` wide with one ``(text, colour)`` line each ``line_px`` rows, to stack
    below a picture (``np.vstack``)."""
    strip = np.full((line_px * len(lines) + 12, width, 3), LEGEND_GRAY, np.uint8)
    for i, (text, colour) in enumerate(lines):
        cv2.putText(strip, text, (left_px, line_px + 2 + line_px * i), cv2.FONT_HERSHEY_SIMPLEX, font_scale,
                    colour, 1, cv2.LINE_AA)
    return strip


def png_bytes(image: np.ndarray, what: str = "picture") -> np.ndarray:
    """``image`` (uint8 gray or BGR) encoded as PNG; ``what`` names it if OpenCV cannot."""
    ok, encoded = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise RuntimeError(f"OpenCV could not encode the {what} as PNG")
    return encoded


def save_png(image: np.ndarray, path: str | Path, what: str = "picture") -> Path:
    """Write ``image`` to ``path`` as PNG, whole or not at all; returns the path."""
    path = Path(path)
    encoded = png_bytes(image, what)
    with atomic_path(path) as tmp:
        tmp.write_bytes(encoded.tobytes())
    return path


def save_figure(fig, path: str | Path, **savefig) -> None:
    """Write the matplotlib figure ``fig`` to ``path`` as PNG, whole or not at all, and close it.

    ``savefig`` goes to ``Figure.savefig`` (default ``dpi=100``).
    """
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", **{"dpi": 100, **savefig})
    plt.close(fig)
