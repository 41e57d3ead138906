"""The test areas cut from a query image: centred crops (thesis Fig. 5.1) and parts (Fig. 5.2).

A *cut* is a window of the query image handed to ``Method.locate``. The
method answers with the map position of the cut's centre, so the truth of a
cut is the floor position of the cut's centre: the query's pose plus the
cut's centre offset from the image centre, rotated by the query's yaw.

- Full crops ``HxW`` are centred on the image centre (the thesis used
  200x300, 120x160 and 60x120 of its 240x320 images).
- Parts are the top, middle and bottom third of the image, half its width,
  centred horizontally: 80x160 at rows 0–80, 80–160 and 160–240 of a 240x320
  image. They are written with crop ``80x160`` (``H//3 x W//2``) and part
  ``top``/``middle``/``bottom``; full crops have part ``full``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ..errors import UserError

FULL = "full"
PART_NAMES = ("top", "middle", "bottom")
ALL_PARTS = (FULL, *PART_NAMES)
_CROP_RE = re.compile(r"^\s*(\d+)\s*[xX×]\s*(\d+)\s*$")


def parse_crop(text: str) -> tuple[int, int]:
    """Parse ``"HxW"`` (rows x columns) into ``(H, W)``.

    Raises
    ------
    UserError
        When the text is not two positive integers joined by ``x``.
    """
    match = _CROP_RE.match(str(text))
    if not match or int(match[1]) < 1 or int(match[2]) < 1:
        raise UserError(f"crop {text!r}: expected HxW with positive integers, e.g. 120x160")
    return int(match[1]), int(match[2])


def crop_label(height: int, width: int) -> str:
    """The ``HxW`` spelling used in trials and tables."""
    return f"{height}x{width}"


def check_parts(parts) -> tuple[str, ...]:
    """Validate part names; return them as a tuple."""
    parts = tuple(parts)
    unknown = [p for p in parts if p not in ALL_PARTS]
    if unknown or not parts:
        raise UserError(f"parts {unknown or '(none)'}: choose one or more of {', '.join(ALL_PARTS)}")
    return parts


@dataclass(frozen=True)
class Cut:
    """One window of a query image.

    Attributes
    ----------
    crop : str
        ``HxW`` of the window.
    part : str
        ``full`` for a centred crop, else ``top``/``middle``/``bottom``.
    row0, col0 : int
        Top-left pixel of the window in the query image.
    """

    crop: str
    part: str
    row0: int
    col0: int

    @property
    def size(self) -> tuple[int, int]:
        return parse_crop(self.crop)

    def apply(self, image: np.ndarray) -> np.ndarray:
        """The window of ``image`` (a view, no copy)."""
        h, w = self.size
        return image[self.row0:self.row0 + h, self.col0:self.col0 + w]

    def centre_offset(self, image_size: tuple[int, int]) -> tuple[float, float]:
        """``(du, dv)``: the window centre minus the image centre, in image pixels (column, row)."""
        h, w = self.size
        height, width = image_size
        return (self.col0 + (w - 1) / 2 - (width - 1) / 2,
                self.row0 + (h - 1) / 2 - (height - 1) / 2)


def centred_crop(height: int, width: int, image_size: tuple[int, int]) -> Cut:
    """A ``height x width`` window centred on an image of ``image_size = (H, W)``."""
    image_h, image_w = image_size
    if height > image_h or width > image_w:
        raise UserError(f"crop {crop_label(height, width)} is larger than the query images "
                        f"({crop_label(image_h, image_w)}); choose a smaller --crops")
    return Cut(crop_label(height, width), FULL, (image_h - height) // 2, (image_w - width) // 2)


def part_cut(part: str, image_size: tuple[int, int]) -> Cut:
    """The top, middle or bottom third of an image, half its width, centred horizontally."""
    image_h, image_w = image_size
    height, width = image_h // 3, image_w // 2
    if height < 1 or width < 1:
        raise UserError(f"query images of {crop_label(image_h, image_w)} are too small for parts")
    return Cut(crop_label(height, width), part, PART_NAMES.index(part) * height, (image_w - width) // 2)


def cuts_for(crops, parts, image_size: tuple[int, int]) -> tuple[tuple[Cut, ...], tuple[Cut, ...]]:
    """The full crops and the parts to cut from images of ``image_size``.

    Parameters
    ----------
    crops : iterable of str
        ``HxW`` crops; used when ``"full"`` is among ``parts``.
    parts : iterable of str
        Any of ``full``, ``top``, ``middle``, ``bottom``.
    image_size : (int, int)
        ``(H, W)`` of the query images.

    Returns
    -------
    full, partial : tuple of Cut
        Centred crops, and the part windows.
    """
    parts = check_parts(parts)
    full = tuple(centred_crop(*parse_crop(c), image_size) for c in crops) if FULL in parts else ()
    partial = tuple(part_cut(p, image_size) for p in PART_NAMES if p in parts)
    return full, partial
