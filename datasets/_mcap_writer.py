"""Writing groundmap's ROS 2 MCAP files: :class:`Ros2Writer`, :class:`SessionWriter`, :func:`write_session`.

A ``ros2`` profile file that ROS 2 tools, Foxglove and ``rosbags`` read:
``sensor_msgs/msg/CompressedImage`` on ``/camera/image/compressed`` and
``geometry_msgs/msg/PoseStamped`` on ``/robot/pose``, in small chunks flushed
as they fill, with the ``groundmap`` metadata record written first so that a
recording killed half-way still says what it is. Chunks of images that are
already JPEG or PNG are stored uncompressed (zstd gains nothing on them);
every channel says its QoS as ``ros2 bag record`` does
(``offered_qos_profiles``), latched (transient local) where asked, so
``ros2 bag play`` latches the map.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import cv2
import numpy as np
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from ..errors import UserError
from . import _ros_messages as ros_messages
from ._atomic import atomic_path
from ._frames import READING_FLOOR
from ._plan import SurveyPlan
from ._ros_encoding import Ros2Encoder
from ._ros_messages import qos_profile_yaml
from ._session import Frame, Pose, Session

IMAGE_TOPIC = "/camera/image/compressed"
POSE_TOPIC = "/robot/pose"
IMAGE_FRAME_ID = "camera"
POSE_FRAME_ID = "floor"
#: Odometry is published as ROS robots publish it: ``odom`` → ``base_link``.
ODOMETRY_TOPIC = "/odom"
ODOMETRY_FRAME_ID = "odom"
ODOMETRY_CHILD_FRAME_ID = "base_link"
METADATA_NAME = "groundmap"
ATTACHMENT_NAME = "groundmap-session.json"
ROLES = ("survey", "queries", "track", "")
DEFAULT_CHUNK_SIZE = 64 * 1024
#: Pixel poses (map pixels, not metres) go on a frame of their own: ``map`` is a metric frame (REP 105).
PIXEL_FRAME_ID = "map_px"
#: Where static transforms go, as tf2's static broadcaster publishes them.
TF_STATIC_TOPIC = "/tf_static"
#: Where moving transforms go (a localizer's ``map → odom``).
TF_TOPIC = "/tf"
#: Chunk compression by name: ``none`` for files of already-compressed images, ``zstd`` for the rest.
COMPRESSIONS = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}


def _library() -> str:
    try:
        from importlib.metadata import version

        ours = version("groundmap")
    except Exception:  # noqa: BLE001 - not installed as a distribution (running from a checkout)
        ours = "dev"
    return f"groundmap/{ours} {LIBRARY_IDENTIFIER}"


def _metadata_strings(role: str, mm_per_px: float | None, meta: dict) -> dict[str, str]:
    """The ``groundmap`` record: role, mm_per_px, floor and seed as text, everything else as JSON."""
    out = {"role": role}
    if mm_per_px is not None:
        out["mm_per_px"] = repr(float(mm_per_px))
    for key, value in meta.items():
        if isinstance(value, SurveyPlan):
            value = value.to_dict()
        if key in ("floor", "seed") and isinstance(value, (str, int, np.integer)):
            out[key] = str(value)
            continue
        try:
            out[key] = json.dumps(value, sort_keys=True, default=_json_default)
        except (TypeError, ValueError) as exc:
            raise UserError(f"session metadata {key!r}: cannot be stored as JSON ({exc})") from None
    return out


def _json_default(value):
    """NumPy scalars and arrays in metadata become plain JSON numbers and lists."""
    if isinstance(value, (np.generic, np.ndarray)):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


class _FlushingFile:
    """A file whose every write reaches the operating system at once.

    The MCAP writer writes a chunk when it fills; passing each write straight
    on means a SIGKILL loses only the chunk being filled.
    """

    def __init__(self, path: Path, fsync: bool):
        self._file = open(path, "wb")
        self._fsync = fsync

    def write(self, data) -> int:
        n = self._file.write(data)
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())
        return n

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class Ros2Writer:
    """An MCAP file of ROS 2 messages (``ros2`` profile, CDR), written as they come.

    The base of :class:`SessionWriter`, and of any other file groundmap
    writes for ROS 2 tools and Foxglove (e.g. the poses of ``groundmap
    track``): the ``groundmap`` metadata record first, then messages on
    topics registered when first used, in small zstd chunks flushed as they
    fill.

    Parameters
    ----------
    path : path-like
        Output ``.mcap`` file (written in place).
    role : {"survey", "queries", "track", ""}
    mm_per_px : float or None
        Scale, stored in the metadata record.
    meta : dict, optional
        More metadata: ``floor``, ``seed``, ``plan`` (a SurveyPlan or its dict)
        and anything JSON-serialisable.
    image_format : {"jpeg", "png"}
        How :meth:`add_image` encodes by default. PNG is lossless; JPEG is
        what a robot would record.
    jpeg_quality : int
        1–100.
    chunk_size : int
        Bytes per chunk. Small chunks bound what a crash can lose.
    compression : {"zstd", "none"}
        Chunk compression; ``none`` where the messages are mostly JPEG or PNG
        bytes already (:class:`SessionWriter`'s default).
    fsync : bool
        Also ``fsync`` each write (survives a power cut, not just a killed process).
    mirror : callable, optional
        ``mirror(topic, type_name, stamp_ns, data)`` is given every message
        (CDR bytes) as it is written: a live view shows what the file gets.

    Use as a context manager; the file is finished (footer and summary
    written) on leaving the block, also after an exception or Ctrl-C.
    """

    def __init__(self, path, *, role: str, mm_per_px: float | None, meta: dict | None = None,
                 image_format: str = "jpeg", jpeg_quality: int = 95,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, fsync: bool = False, mirror=None,
                 compression: str = "zstd"):
        if role not in ROLES:
            raise UserError(f"role {role!r}: must be one of {', '.join(r for r in ROLES if r)}")
        _check_image_format(image_format)
        if not 1 <= int(jpeg_quality) <= 100:
            raise UserError(f"JPEG quality {jpeg_quality}: must be 1..100")
        if mm_per_px is not None and not (np.isfinite(mm_per_px) and mm_per_px > 0):
            raise UserError(f"mm_per_px {mm_per_px}: must be a positive number")
        self.path = Path(path)
        self.image_format = image_format
        self._jpeg_quality = int(jpeg_quality)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _FlushingFile(self.path, fsync)
        except OSError as exc:
            raise UserError(f"{self.path}: cannot write ({exc.strerror})") from exc
        if compression not in COMPRESSIONS:
            raise UserError(f"compression {compression!r}: must be one of {', '.join(COMPRESSIONS)}")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._writer.start(profile="ros2", library=_library())
        strings = _metadata_strings(role, mm_per_px, dict(meta or {}))
        self._writer.add_metadata(METADATA_NAME, strings)
        # pymcap-cli's doctor (and some tools) want an attachment; this one repeats the metadata.
        now = time.time_ns()
        self._writer.add_attachment(now, now, ATTACHMENT_NAME, "application/json",
                                    json.dumps(strings, indent=1, sort_keys=True).encode())
        self._codec = Ros2Encoder()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence: dict[str, int] = {}
        self._mirror = mirror
        self._closed = False

    def channel(self, topic: str, type_name: str, *, latched: bool = False) -> int:
        """The id of ``topic``'s channel, registered (with its type's schema and QoS) on first use.

        ``latched`` offers transient-local durability (:func:`qos_profile_yaml`):
        ``ros2 bag play`` then latches the topic, as a map or ``/tf_static`` needs.

        Raises
        ------
        UserError
            When the topic was registered with another type.
        """
        if topic in self._channels:
            channel_id, known = self._channels[topic]
            if known != type_name:
                raise UserError(f"{self.path}: topic {topic} carries {known}, not {type_name}")
            return channel_id
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                type_name, "ros2msg", ros_messages.definition(type_name))
        channel_id = self._writer.register_channel(topic, "cdr", self._schemas[type_name],
                                                   {"offered_qos_profiles": qos_profile_yaml(latched=latched)})
        self._channels[topic] = (channel_id, type_name)
        self._sequence[topic] = 0
        return channel_id

    def _write(self, topic: str, type_name: str, stamp_ns: int, data: bytes) -> None:
        channel_id = self.channel(topic, type_name)
        self._writer.add_message(channel_id, stamp_ns, data, stamp_ns, self._sequence[topic])
        self._sequence[topic] += 1
        if self._mirror is not None:
            self._mirror(topic, type_name, stamp_ns, data)

    def add_pose(self, topic: str, stamp_ns: int, pose: Pose, *, frame_id: str = POSE_FRAME_ID,
                 rotation: tuple | None = None) -> None:
        """Write ``pose`` as a ``geometry_msgs/msg/PoseStamped`` (yaw as a quaternion about +z)."""
        stamp = int(stamp_ns)
        self._write(topic, ros_messages.POSE_STAMPED, stamp, self._codec.pose_stamped(stamp, pose, frame_id, rotation))

    def add_odometry(self, topic: str, stamp_ns: int, pose: Pose, *, speed_m_s: float = 0.0,
                     yaw_rate: float = 0.0, frame_id: str = ODOMETRY_FRAME_ID,
                     child_frame_id: str = ODOMETRY_CHILD_FRAME_ID) -> None:
        """Write ``pose`` and the measured twist as a ``nav_msgs/msg/Odometry`` (covariances left 0: unknown)."""
        stamp = int(stamp_ns)
        self._write(topic, ros_messages.ODOMETRY, stamp,
                    self._codec.odometry(stamp, pose, speed_m_s, yaw_rate, frame_id, child_frame_id))

    def add_pose_with_covariance(self, topic: str, stamp_ns: int, pose: Pose, covariance, *,
                                 frame_id: str = POSE_FRAME_ID) -> None:
        """Write ``pose`` and its 3×3 covariance of (x, y, yaw) as a
        ``geometry_msgs/msg/PoseWithCovarianceStamped`` (:meth:`Ros2Encoder.pose_with_covariance`)."""
        stamp = int(stamp_ns)
        self._write(topic, ros_messages.POSE_WITH_COVARIANCE_STAMPED, stamp,
                    self._codec.pose_with_covariance(stamp, pose, covariance, frame_id))

    def add_static_transforms(self, stamp_ns: int, transforms) -> None:
        """Write ``(parent, child, (x, y, z), (qx, qy, qz, qw))`` transforms as one latched
        ``tf2_msgs/msg/TFMessage`` on :data:`TF_STATIC_TOPIC` (:func:`datasets._frames.mount_transforms`)."""
        stamp = int(stamp_ns)
        self.channel(TF_STATIC_TOPIC, ros_messages.TF_MESSAGE, latched=True)
        self._write(TF_STATIC_TOPIC, ros_messages.TF_MESSAGE, stamp, self._codec.tf_message(stamp, transforms))

    def add_transforms(self, stamp_ns: int, transforms) -> None:
        """Write moving transforms (as :meth:`add_static_transforms` takes them) on :data:`TF_TOPIC`."""
        stamp = int(stamp_ns)
        self._write(TF_TOPIC, ros_messages.TF_MESSAGE, stamp, self._codec.tf_message(stamp, transforms))

    def add_serialized(self, topic: str, type_name: str, stamp_ns: int, data: bytes) -> None:
        """Write a message already serialised (CDR) by :attr:`encoder`."""
        self._write(topic, type_name, int(stamp_ns), data)

    def add_image(self, topic: str, stamp_ns: int, image: np.ndarray, *, frame_id: str = IMAGE_FRAME_ID,
                  image_format: str | None = None, what: str = "image") -> None:
        """Encode ``image`` (uint8 H×W or H×W×3) and write it as a ``sensor_msgs/msg/CompressedImage``.

        ``image_format`` overrides the writer's format for this image;
        ``what`` names the image in error messages.
        """
        image_format = image_format or self.image_format
        self.add_encoded_image(topic, stamp_ns, image_format, self.encode_image(image, image_format, what=what),
                               frame_id=frame_id)

    def encode_image(self, image: np.ndarray, image_format: str, *, what: str = "image") -> np.ndarray:
        """``image`` (uint8 H×W or H×W×3) compressed as ``image_format`` ("png" or "jpeg"), as bytes."""
        _check_image_format(image_format)
        if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
            raise UserError(f"{what}: image must be uint8 H×W or H×W×3, got {image.dtype} {image.shape}")
        params = [cv2.IMWRITE_JPEG_QUALITY, self._jpeg_quality] if image_format == "jpeg" else []
        ok, encoded = cv2.imencode(".jpg" if image_format == "jpeg" else ".png", image, params)
        if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
            raise UserError(f"{what}: OpenCV could not encode the image")
        return encoded

    def add_encoded_image(self, topic: str, stamp_ns: int, image_format: str, encoded, *,
                          frame_id: str = IMAGE_FRAME_ID) -> None:
        """Write already compressed image bytes (:meth:`encode_image`) as a ``CompressedImage``."""
        stamp = int(stamp_ns)
        self._write(topic, ros_messages.COMPRESSED_IMAGE, stamp,
                    self._codec.compressed_image(stamp, image_format, encoded, frame_id))

    def add_message(self, topic: str, type_name: str, stamp_ns: int, message) -> None:
        """Write a message object of the ``rosbags`` type store (see :meth:`message_type`)."""
        self._write(topic, type_name, int(stamp_ns), self._codec.serialize(message, type_name))

    @property
    def encoder(self) -> Ros2Encoder:
        """The encoder of this file's messages, to serialise a message once for several sinks."""
        return self._codec

    def message_type(self, type_name: str):
        """The ``rosbags`` class of a type of :data:`datasets._ros_messages.DEFINITIONS` (or of one of
        their dependencies, e.g. ``foxglove_msgs/msg/Point2``), to build messages with."""
        return self._codec.message_type(type_name)

    def flush(self) -> None:
        """Close the current chunk and push it to disk now (slow triggers call this per frame)."""
        self._writer.flush()

    def close(self) -> None:
        """Finish the file (summary, footer); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _check_image_format(image_format: str) -> None:
    if image_format not in ("jpeg", "png"):
        raise UserError(f"image format {image_format!r}: must be jpeg or png")


class SessionWriter(Ros2Writer):
    """Write frames to an MCAP session file as they come.

    Images go to ``sensor_msgs/msg/CompressedImage`` on :data:`IMAGE_TOPIC`,
    poses to ``geometry_msgs/msg/PoseStamped`` on :data:`POSE_TOPIC`. The
    parameters are those of :class:`Ros2Writer` (``path``, ``role``,
    ``mm_per_px``, ``meta``, ``image_format``, ``jpeg_quality``,
    ``chunk_size``, ``fsync``); see :func:`write_session` for an atomic write
    of a finished session. Its poses are the camera's in the image floor, and
    its ``groundmap`` record says so (``frames`` = ``floor``), whatever
    reading the session it copies had.
    """

    def __init__(self, path, **options):
        options.setdefault("compression", "none")   # JPEG/PNG frames: zstd gains nothing on them
        options["meta"] = {**(options.get("meta") or {}), "frames": READING_FLOOR}
        super().__init__(path, **options)
        self._last_stamp: int | None = None
        self.frames_written = 0
        self.channel(IMAGE_TOPIC, ros_messages.COMPRESSED_IMAGE)
        self.channel(POSE_TOPIC, ros_messages.POSE_STAMPED)

    def add(self, frame: Frame) -> None:
        """Append one frame: its pose (if any) first, then its image, both stamped ``frame.stamp_ns``.

        The pose goes first so that a chunk boundary between the two never
        leaves an image whose pose is in a chunk that a crash lost.
        """
        stamp = int(frame.stamp_ns)
        if self._last_stamp is not None and stamp <= self._last_stamp:
            raise UserError(f"frame {frame.index}: stamp {stamp} ns is not after the previous frame's "
                            f"{self._last_stamp} ns; stamps must increase (images pair with poses by stamp)")
        image = frame.image
        if image.dtype != np.uint8 or image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
            raise UserError(f"frame {frame.index}: image must be uint8 H×W or H×W×3, "
                            f"got {image.dtype} {image.shape}")
        if frame.pose is not None:
            self.add_pose(POSE_TOPIC, stamp, frame.pose)
        self.add_image(IMAGE_TOPIC, stamp, image, what=f"frame {frame.index}")
        self._last_stamp = stamp
        self.frames_written += 1

    def __enter__(self) -> "SessionWriter":
        return self


def write_session(session: Session, path, **options) -> Path:
    """Write a whole session to ``path`` atomically (temporary file, then rename).

    Parameters
    ----------
    session : Session
    path : path-like
    **options
        Passed to :class:`SessionWriter` (``image_format``, ``jpeg_quality``,
        ``chunk_size``, ``fsync``).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = Path(path)
    with atomic_path(path) as tmp, SessionWriter(tmp, role=session.role, mm_per_px=session.mm_per_px,
                                                 meta=session.meta, **options) as writer:
        for frame in session.frames:
            writer.add(frame)
    return path
