"""Where recorded frames come from: a camera, a folder of images, a video file.

Every source hands out :class:`Capture` objects one at a time through
:meth:`FrameSource.next_frame`; the recorder decides which to keep. A live
source (a camera) stamps frames with the wall clock and can be asked for a
*fresh* frame, taken after the operator pressed Enter rather than one that
waited in the driver's queue.
"""

from __future__ import annotations

import csv
import glob
import math
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import UserError
from ._message_decoding import MessageError, to_uint8_bgr
from ._session import Pose

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
_NS = 1_000_000_000


@dataclass
class Capture:
    """One frame from a source: image (uint8 gray or BGR), stamp, and a pose if the source knows it."""

    image: np.ndarray
    stamp_ns: int
    pose: Pose | None = None
    name: str = ""


class FrameSource:
    """Base of all sources: ``next_frame`` until it returns None, then ``close``."""

    #: True for cameras: frames are taken now, and a fresh one can be asked for.
    live = False
    description = ""

    def next_frame(self, fresh: bool = False) -> Capture | None:
        """The next frame, or None when the source has no more.

        Parameters
        ----------
        fresh : bool
            For a live source, drop frames queued before this call.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the device or file."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_API_NAMES = {"auto": None, "v4l2": cv2.CAP_V4L2, "any": cv2.CAP_ANY, "images": cv2.CAP_IMAGES}


def parse_device(text: str) -> int | str:
    """A camera device from the command line: ``"0"`` → index 0, anything else a path or pattern."""
    return int(text) if re.fullmatch(r"\d+", text.strip()) else text


class CameraSource(FrameSource):
    """A V4L2/USB camera through ``cv2.VideoCapture``.

    Parameters
    ----------
    device : int or str
        Device index (``0``), device path (``/dev/video2``), or, with
        ``api="images"``, an image-sequence pattern such as ``frames_%04d.png``
        (which lets the capture path be tested without a camera).
    api : {"auto", "v4l2", "any", "images"}
        OpenCV capture back end; ``auto`` is V4L2 on Linux for indices and
        ``/dev`` paths, else any.
    width, height : int
        Size asked of the camera (the thesis's 320×240); what it delivers is
        in :attr:`size` and :attr:`description`.

    Raises
    ------
    UserError
        When the device does not open or gives no first frame.
    """

    live = True
    # A V4L2 driver queues a few frames; grabbing this many leaves one taken after the call.
    _QUEUED_FRAMES = 4

    def __init__(self, device: int | str = 0, *, api: str = "auto", width: int = 320, height: int = 240):
        if api not in _API_NAMES:
            raise UserError(f"camera API {api!r}: choose one of {', '.join(_API_NAMES)}")
        backend = _API_NAMES[api]
        if backend is None:
            local = isinstance(device, int) or str(device).startswith("/dev/")
            backend = cv2.CAP_V4L2 if sys.platform.startswith("linux") and local else cv2.CAP_ANY
        self._drain = 0 if backend == cv2.CAP_IMAGES else self._QUEUED_FRAMES
        self._capture = cv2.VideoCapture(device, backend)
        label = f"camera {device}"
        if not self._capture.isOpened():
            raise UserError(f"{label}: cannot open it ({_backend_name(backend)}); check the index or path "
                            "(ls /dev/video*), that it is plugged in and that no other program uses it")
        self._capture.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        self._capture.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        ok, first = self._capture.read()
        if not ok or first is None:
            self.close()
            raise UserError(f"{label}: opened but gave no frame; check the camera")
        self._pending: np.ndarray | None = first
        self.size = (first.shape[1], first.shape[0])
        fps = self._capture.get(cv2.CAP_PROP_FPS)
        got = f"{self.size[0]}×{self.size[1]}" + (f" at {fps:g} fps" if fps and math.isfinite(fps) else "")
        note = "" if self.size == (width, height) else f" (asked {width}×{height}; the camera chose otherwise)"
        self.description = f"{label} via {_backend_name(backend)}: {got}{note}"

    def next_frame(self, fresh: bool = False) -> Capture | None:
        if self._pending is not None and not (fresh and self._drain):
            image, self._pending = self._pending, None
        else:
            self._pending = None
            for _ in range(self._drain if fresh else 0):
                self._capture.grab()
            ok, image = self._capture.read()
            if not ok or image is None:
                return None
        return Capture(to_uint8_bgr(image), time.time_ns(), None, "camera")

    def close(self) -> None:
        self._capture.release()


def _backend_name(backend: int) -> str:
    names = {cv2.CAP_V4L2: "V4L2", cv2.CAP_ANY: "any back end", cv2.CAP_IMAGES: "image sequence"}
    return names.get(backend, str(backend))


def _natural_key(path: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def list_images(spec: str) -> list[Path]:
    """Image files of a folder (by suffix) or a glob pattern, in natural order (2 before 10)."""
    path = Path(spec)
    if path.is_dir():
        files = [p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
    else:
        files = [Path(p) for p in glob.glob(spec) if Path(p).is_file()]
    if not files:
        raise UserError(f"{spec}: no image files found (give a folder of {', '.join(IMAGE_SUFFIXES[:3])} ... "
                        "files or a glob such as 'frames/*.png')")
    return sorted(files, key=_natural_key)


def read_pose_csv(path: str | Path) -> dict[str, tuple[Pose | None, int | None]]:
    """Poses by image file name from a CSV with columns ``file,x_m,y_m[,yaw][,stamp_ns]``.

    ``yaw`` is in radians (0 when the column is absent); ``stamp_ns`` is optional.
    A row whose ``x_m`` and ``y_m`` are both empty is an image without a pose
    (as ``groundmap export`` writes such a frame).
    """
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from exc
    except (csv.Error, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not a CSV file ({exc})") from exc
    if not rows or not {"file", "x_m", "y_m"} <= set(rows[0]):
        raise UserError(f"{path}: needs a header with columns file,x_m,y_m (optional yaw, stamp_ns)")
    poses = {}
    for line, row in enumerate(rows, start=2):
        if not (row.get("x_m") or "").strip() and not (row.get("y_m") or "").strip():
            stamp = row.get("stamp_ns")
            poses[Path(row["file"]).name] = (None, int(stamp) if stamp and stamp.isdigit() else None)
            continue
        try:
            pose = Pose(float(row["x_m"]), float(row["y_m"]), float(row.get("yaw") or 0.0))
            stamp = int(row["stamp_ns"]) if row.get("stamp_ns") else None
        except (TypeError, ValueError):
            raise UserError(f"{path}:{line}: x_m, y_m, yaw must be numbers and stamp_ns an integer") from None
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.yaw)):
            raise UserError(f"{path}:{line}: pose values must be finite")
        poses[Path(row["file"]).name] = (pose, stamp)
    return poses


def _describe_image(image: np.ndarray) -> str:
    """``320×240 colour 8-bit``: what must be the same in every frame of a session."""
    channels = 1 if image.ndim == 2 else image.shape[2]
    kind = "gray" if channels == 1 else "colour"
    return f"{image.shape[1]}×{image.shape[0]} {kind} {image.dtype.itemsize * 8}-bit"


def _check_alike(files: list[Path], spec: str) -> None:
    """Refuse, before anything is written, image files that do not decode or differ in size or depth.

    A session is one camera: frames of another size or bit depth are another
    camera (or a picture that strayed into the folder), and the map built
    from them would be wrong without a word.
    """
    first_kind = first_file = None
    for path in files:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise UserError(f"{path}: cannot read this image (corrupt or not an image); remove it or "
                            "pick the images with a glob")
        kind = _describe_image(image)
        if first_kind is None:
            first_kind, first_file = kind, path
        elif kind != first_kind:
            raise UserError(f"{spec}: frames of mixed size or depth: {first_file.name} is {first_kind}, "
                            f"{path.name} is {kind}; record each camera's images separately")


class ImageFolderSource(FrameSource):
    """Images of a folder or glob, in natural order, optionally with poses from a CSV.

    Frames are stamped one second apart (or by the CSV's ``stamp_ns``), so an
    interval trigger of N seconds keeps every N-th image.
    """

    def __init__(self, spec: str, poses_csv: str | Path | None = None):
        self._files = list_images(spec)
        self._poses = read_pose_csv(poses_csv) if poses_csv else None
        if self._poses is not None:
            missing = [p.name for p in self._files if p.name not in self._poses]
            if missing:
                raise UserError(f"{poses_csv}: no pose for {len(missing)} image(s), first {missing[0]!r}; "
                                "add rows or pick the images with a glob")
        _check_alike(self._files, spec)
        self._next = 0
        self.description = f"{len(self._files)} images from {spec}"

    def __len__(self) -> int:
        return len(self._files)

    def next_frame(self, fresh: bool = False) -> Capture | None:
        if self._next >= len(self._files):
            return None
        path = self._files[self._next]
        self._next += 1
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise UserError(f"{path}: cannot read this image (corrupt or not an image)")
        try:
            image = to_uint8_bgr(image)
        except MessageError as exc:
            raise UserError(f"{path}: {exc}") from None
        pose, stamp = self._poses[path.name] if self._poses is not None else (None, None)
        return Capture(image, stamp if stamp is not None else self._next * _NS, pose, path.name)


class VideoSource(FrameSource):
    """Frames of a video file, stamped by their position in the video."""

    def __init__(self, path: str | Path):
        self._path = Path(path)
        if not self._path.is_file():
            raise UserError(f"{self._path}: no such video file")
        if cv2.haveImageReader(str(self._path)):   # FFMPEG would open a picture as a one-frame stream
            raise UserError(f"{self._path}: is a picture, not a video; record pictures with "
                            "`groundmap record images`")
        self._capture = cv2.VideoCapture(str(self._path))
        if not self._capture.isOpened():
            raise UserError(f"{self._path}: OpenCV cannot open this video (unknown format or codec)")
        self._fps = self._capture.get(cv2.CAP_PROP_FPS) or 0.0
        self._count = 0
        n = self._capture.get(cv2.CAP_PROP_FRAME_COUNT)
        n = int(n) if math.isfinite(n) and n > 0 else 0   # unknown length: FFMPEG says -2**63
        ok, first = self._capture.read()
        if not ok or first is None:
            self.close()
            raise UserError(f"{self._path}: OpenCV opened it but read no frame; is it a video?")
        self._pending: np.ndarray | None = first
        self._size = first.shape
        self.description = f"video {self._path}" + (f" ({n} frames at {self._fps:g} fps)" if n else "")

    def next_frame(self, fresh: bool = False) -> Capture | None:
        if self._pending is not None:
            ok, image, self._pending = True, self._pending, None
        else:
            ok, image = self._capture.read()
        if not ok or image is None:
            return None
        if image.shape != self._size:
            raise UserError(f"{self._path}: frame {self._count} is {image.shape[1]}×{image.shape[0]}, the "
                            f"first was {self._size[1]}×{self._size[0]}; a session needs one frame size")
        self._count += 1
        if self._fps > 0:
            stamp = round(self._count / self._fps * _NS)
        else:
            stamp = self._count * _NS
        return Capture(to_uint8_bgr(image), stamp, None, f"{self._path.name} frame {self._count - 1}")

    def close(self) -> None:
        self._capture.release()
