"""Write imported images with their poses as a session file like a recorded one."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import cv2
import numpy as np

from ...errors import UserError
from .._atomic import atomic_path
from .._mcap_io import SessionWriter
from .._message_decoding import MessageError, to_uint8_bgr
from .._session import Frame, Pose

#: Images without stamps of their own are stamped this far apart (as ``record images`` does).
STAMP_STEP_NS = 10**9
#: The first stamp of an import without times: 2000-01-01, clearly not a recording's clock.
FIRST_STAMP_NS = 946_684_800 * 10**9


def read_image(path: Path) -> np.ndarray:
    """An image file as the session contract wants it (uint8 gray or BGR)."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise UserError(f"{path}: cannot read this image (missing, corrupt or not an image)")
    try:
        return to_uint8_bgr(image)
    except MessageError as exc:
        raise UserError(f"{path}: {exc}") from None


def write_imported(entries: Iterable[tuple[Path, int | None, Callable[[np.ndarray], Pose]]], out, *,
                   mm_per_px: float, role: str, meta: dict, image_format: str = "png", jpeg_quality: int = 95,
                   progress: Callable[[int], None] | None = None) -> int:
    """Write ``(image path, stamp_ns or None, pose of the image)`` entries to ``out``, atomically.

    The pose is a function of the decoded image (formats give the pose of a
    corner; the centre needs the size). Entries without a stamp are stamped
    :data:`STAMP_STEP_NS` apart. Returns the number of frames written.
    """
    written = 0
    with atomic_path(Path(out)) as tmp:
        with SessionWriter(tmp, role=role, mm_per_px=mm_per_px, meta=meta, image_format=image_format,
                           jpeg_quality=jpeg_quality) as writer:
            for index, (path, stamp, pose_of) in enumerate(entries):
                image = read_image(path)
                stamp = FIRST_STAMP_NS + index * STAMP_STEP_NS if stamp is None else stamp
                writer.add(Frame(index, int(stamp), image, pose_of(image)))
                written += 1
                if progress:
                    progress(1)
    return written
