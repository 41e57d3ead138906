"""HD Ground and Micro-GPS pose lists: an image path, then its image-to-map transform in map pixels.

Both datasets list each image with a row-major 3×3 Euclidean transform
``a b c d e f 0 0 1`` that maps image coordinates ``(u, v, 1)`` (OpenCV's:
pixel centres at integers, (0, 0) the top-left pixel) to map pixels, so
``(c, f)`` is where the image's top-left pixel lies in the map (HD Ground's
README, github.com/JanFabianSchmid/HD_Ground; Micro-GPS reads its
``database.txt`` the same way, an image path on one line and nine numbers on
the next, github.com/zhangaigh/micro-gps-cpp ``src/image_dataset.cpp``).
Map pixels are image pixels (the transform is Euclidean), so with the
camera's scale ``s`` (mm per pixel) a map pixel ``(X, Y)`` is the floor point
``(s X, s Y) / 1000`` metres, and the image's pose is its centre's map
position and the transform's rotation.

HD Ground marks poses it could not verify with a leading ``* ``; they are
skipped and counted. Both datasets also ship query lists without poses
(Micro-GPS's ``*.test``: one image path a line, ``src/image_dataset.cpp``
``loadTestSequenceByName``); such a list is read as images without poses, to
import as queries. The path and its pose may be separated by spaces or a tab. Micro-GPS keeps its scale in
``robot_camera_calibration.txt`` (two rows of the camera-to-robot transform,
then ``mm_per_pixel``; ``src/util.h``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import UserError
from .._session import Pose

#: Micro-GPS's calibration file, in the dataset's folder.
MICROGPS_CALIBRATION = "robot_camera_calibration.txt"


@dataclass
class PoseList:
    """Images with their poses, read from one pose file.

    Attributes
    ----------
    images : list of Path
        Image files, in file order.
    transforms : list of ndarray or None
        The 3×3 image-to-map transform (map pixels) of each image; None
        every one in a list without poses.
    unverified : int
        Entries skipped because their pose was marked unverified (``* ``).
    """

    images: list[Path]
    transforms: list[np.ndarray | None]
    unverified: int = 0

    @property
    def posed(self) -> bool:
        """Whether the list gives poses (a query list of bare paths does not)."""
        return bool(self.transforms) and self.transforms[0] is not None


def _numbers(text: str) -> list[float] | None:
    try:
        return [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        return None


def _transform(values: list[float], where: str) -> np.ndarray:
    if len(values) != 9:
        raise UserError(f"{where}: {len(values)} numbers; a pose is 9 ('a b c d e f 0 0 1')")
    matrix = np.array(values, float).reshape(3, 3)
    if not np.isfinite(matrix).all():
        raise UserError(f"{where}: the pose holds a number that is not finite")
    if not np.allclose(matrix[2], (0.0, 0.0, 1.0), atol=1e-6):
        raise UserError(f"{where}: the pose's last row is {matrix[2].tolist()}, not 0 0 1")
    rotation = matrix[:2, :2]
    if abs(np.linalg.det(rotation) - 1.0) > 1e-3 or not np.allclose(rotation @ rotation.T, np.eye(2), atol=1e-3):
        raise UserError(f"{where}: the pose's 2×2 part {rotation.round(4).tolist()} is not a rotation; "
                        "these formats hold Euclidean transforms in map pixels")
    return matrix


def _entries(path: Path, lines: list[str]) -> list[tuple[int, str]]:
    """``(line number, text)`` of the lines that are not blank or comments."""
    return [(k, line.strip()) for k, line in enumerate(lines, start=1)
            if line.strip() and not line.strip().startswith("#")]


def _is_pose_less(entries: list[tuple[int, str]]) -> bool:
    """A list of bare image paths: no line holds numbers or a '* ' mark, none has text after its path."""
    return all(_numbers(text) is None and not text.startswith("*") and len(text.split(None, 1)) == 1
               for _, text in entries)


def read_pose_list(path, *, allow_unverified_marker: bool) -> PoseList:
    """Read a pose file: an image path, then its 9 numbers (on its line or the next), or bare paths.

    Parameters
    ----------
    path : path-like
        The pose file; image paths are relative to its folder.
    allow_unverified_marker : bool
        HD Ground: a pose starting with ``* `` is unverified and skipped.
        Otherwise such a line is an error.

    Raises
    ------
    UserError
        Unreadable file, a path without a pose, a pose that is not 9 numbers
        of a Euclidean transform; the message names file and line.
    """
    path = Path(path)
    try:
        entries = _entries(path, path.read_text(encoding="utf-8").splitlines())
    except OSError as exc:
        raise UserError(f"{path}: cannot read the pose file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file") from None
    if entries and _is_pose_less(entries):
        return PoseList([path.parent / text for _, text in entries], [None] * len(entries))
    out = PoseList([], [])
    k = 0
    while k < len(entries):
        number, line = entries[k]
        k += 1
        where = f"{path}:{number}"
        if _numbers(line) is not None or line.startswith("*"):
            raise UserError(f"{where}: a pose without an image path before it")
        name, *rest = line.split(None, 1)
        pose_text, pose_where = (rest[0].strip() if rest else ""), where
        if not pose_text:
            if k >= len(entries):
                raise UserError(f"{where}: image {name} has no pose after it")
            pose_number, pose_text = entries[k]
            pose_where = f"{path}:{pose_number}"
            k += 1
        if pose_text.startswith("*"):
            if not allow_unverified_marker:
                raise UserError(f"{pose_where}: a pose starting with '*' (HD Ground's unverified mark); "
                                "this format has none")
            out.unverified += 1
            continue
        values = _numbers(pose_text)
        if values is None:
            raise UserError(f"{pose_where}: {pose_text[:60]!r} is not 9 numbers")
        out.transforms.append(_transform(values, pose_where))
        out.images.append(path.parent / name)
    if not out.images:
        raise UserError(f"{path}: no image with a usable pose"
                        + (f" ({out.unverified} unverified skipped)" if out.unverified else ""))
    return out


def pose_from_transform(transform: np.ndarray, width: int, height: int, mm_per_px: float, *,
                        centre_at_half: bool = False) -> Pose:
    """The floor pose (image centre, metres; yaw) of an image whose image-to-map transform is ``transform``.

    The centre is ``((W − 1)/2, (H − 1)/2)`` in OpenCV's pixel coordinates (HD Ground's); Micro-GPS's
    own code takes it as ``(W/2, H/2)`` (``centre_at_half``), and its poses are read by its convention.
    """
    half = np.array([width / 2.0, height / 2.0]) if centre_at_half else np.array([(width - 1) / 2.0,
                                                                                    (height - 1) / 2.0])
    centre = transform[:2, :2] @ half + transform[:2, 2]
    scale = mm_per_px / 1000.0
    return Pose(float(centre[0] * scale), float(centre[1] * scale),
                math.atan2(float(transform[1, 0]), float(transform[0, 0])))


def microgps_scale(folder, calibration=None) -> float | None:
    """``mm_per_pixel`` from Micro-GPS's calibration file (``calibration`` or the folder's), None if absent.

    Raises
    ------
    UserError
        When the file is there but its seventh number is not a positive scale.
    """
    path = Path(calibration) if calibration else Path(folder) / MICROGPS_CALIBRATION
    if not path.exists():
        if calibration:
            raise UserError(f"{path}: no such calibration file")
        return None
    values = _numbers(path.read_text(encoding="utf-8", errors="replace"))
    if values is None or len(values) < 7 or not (math.isfinite(values[6]) and values[6] > 0):
        raise UserError(f"{path}: a Micro-GPS calibration is two rows of 3 numbers, then mm_per_pixel > 0")
    return float(values[6])
