"""PathTex / GroundSLAM: an image list with times, and a TUM trajectory of the camera.

GroundSLAM (github.com/sair-lab/GroundSLAM, ``src/dataset.cc`` and its
README) reads a data root holding ``image_names.txt`` (one image name a
line, in ``rgb/`` — ``images/`` or ``image_0/`` in its data) and ``times.txt`` (one time in
seconds a line, the same order); PathTex ships its ground truth as a TUM
trajectory (``timestamp tx ty tz qx qy qz qw``, :mod:`datasets._tum`). Each
image takes the trajectory's pose nearest in time, within a tolerance; the
pose is read as the image centre's, in metres, and the quaternion's yaw as
the yaw of the image axes.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path

from ...errors import UserError
from .._session import Pose
from .._tum import parse_stamp_ns, read_tum_trajectory

IMAGE_FOLDERS = ("rgb", "images", "image_0")
DEFAULT_TRAJECTORY = "groundtruth.txt"


@dataclass
class TimedImages:
    """Images with a stamp and the trajectory's pose at it (None: none near enough).

    ``files`` are the lists and the trajectory read; ``mirrored`` says the
    trajectory's camera looks down a z-up world (:func:`datasets._tum.read_tum`).
    """

    images: list[Path]
    stamps_ns: list[int]
    poses: list[Pose | None]
    files: list[Path]
    mirrored: bool = False


def _lines(path: Path) -> list[tuple[int, str]]:
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    return [(k, line.strip().split(",")[0].strip()) for k, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")]


def read_timed_images(root, *, trajectory=None, max_dt_ms: float = 20.0, body_frame: bool = False,
                      mount=None) -> TimedImages:
    """Read a GroundSLAM-style data root and pair each image with its trajectory pose.

    Parameters
    ----------
    root : path-like
        Holds ``image_names.txt``, ``times.txt`` and ``rgb/`` (or ``images/``, ``image_0/``).
    trajectory : path-like, optional
        TUM trajectory; default ``root/groundtruth.txt``.
    max_dt_ms : float
        An image further than this in time from every trajectory pose has none.

    Raises
    ------
    UserError
        Missing files, lists of different lengths, a time that is not a number.
    """
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"{root}: not a folder; give the data root holding image_names.txt and times.txt")
    names = _lines(root / "image_names.txt")
    times = _lines(root / "times.txt")
    if len(names) != len(times):
        raise UserError(f"{root}: image_names.txt lists {len(names)} images but times.txt {len(times)} times")
    folder = next((root / f for f in IMAGE_FOLDERS if (root / f).is_dir()), None)
    if folder is None:
        raise UserError(f"{root}: no image folder ({' or '.join(IMAGE_FOLDERS)})")
    stamps = []
    for number, text in times:
        try:
            stamps.append(parse_stamp_ns(text))
        except ValueError:
            raise UserError(f"{root / 'times.txt'}:{number}: {text!r} is not a time in seconds") from None
    trajectory = Path(trajectory) if trajectory else root / DEFAULT_TRAJECTORY
    read = read_tum_trajectory(trajectory, body_frame=body_frame, mount=mount)
    track = sorted(read.poses, key=lambda p: p[0])
    track_stamps = [s for s, _ in track]
    tolerance = int(max_dt_ms * 1e6)
    poses = []
    for stamp in stamps:
        i = bisect.bisect_left(track_stamps, stamp)
        near = [j for j in (i - 1, i) if 0 <= j < len(track) and abs(track_stamps[j] - stamp) <= tolerance]
        poses.append(track[min(near, key=lambda j: abs(track_stamps[j] - stamp))][1] if near else None)
    return TimedImages([folder / name for _, name in names], stamps, poses,
                       [root / "image_names.txt", root / "times.txt", trajectory], read.mirrored)
