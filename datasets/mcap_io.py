"""Sessions in MCAP: write groundmap's ROS 2 files, read anyone's bags.

Writing (:class:`SessionWriter`, :func:`write_session`) produces a ``ros2``
profile file that ROS 2 tools, Foxglove and ``rosbags`` read:
``sensor_msgs/msg/CompressedImage`` on ``/camera/image/compressed`` and
``geometry_msgs/msg/PoseStamped`` on ``/robot/pose``, in small zstd chunks
flushed as they fill, with the ``groundmap`` metadata record written first so
that a recording killed half-way still says what it is. Its base
:class:`Ros2Writer` writes the same way on any topics (``groundmap track``'s
poses over the map).

Reading (:func:`load_bag`, :func:`read_session`) walks the file with the
damage-tolerant :class:`datasets.mcap_scan.McapScan`, picks the image and pose
topics by schema name, decodes them (:mod:`datasets.message_decoding`) and
pairs each image with the pose nearest in header stamp.
"""

from __future__ import annotations

import bisect
import json
import math
import os
import re
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from . import ros_messages
from .atomic import atomic_path
from .errors import UserError
from .mcap_scan import Damage, McapScan
from .message_decoding import DecodedImage, MessageError, decoder_for, kind_of, unsupported_encoding
from .plan import SurveyPlan
from .ros_encoding import Ros2Encoder
from .session import Frame, Pose, Session

IMAGE_TOPIC = "/camera/image/compressed"
POSE_TOPIC = "/robot/pose"
IMAGE_FRAME_ID = "camera"
POSE_FRAME_ID = "floor"
#: Odometry is published as ROS robots publish it: ``odom`` → ``base_link``.
ODOMETRY_TOPIC = "/odom"
ODOMETRY_FRAME_ID = "odom"
ODOMETRY_CHILD_FRAME_ID = "base_link"
METADATA_NAME = "groundmap"
#: The file that makes a folder a rosbag2 bag.
ROSBAG2_METADATA = "metadata.yaml"
ATTACHMENT_NAME = "groundmap-session.json"
#: Images and poses whose header stamps differ by more than this are not paired.
PAIR_TOLERANCE_NS = 20_000_000
ROLES = ("survey", "queries", "track", "")
DEFAULT_CHUNK_SIZE = 64 * 1024


class SessionWarning(UserWarning):
    """Something in a session was skipped or lost; the rest was read."""


def _library() -> str:
    try:
        from importlib.metadata import version

        ours = version("groundmap")
    except Exception:  # noqa: BLE001 - not installed as a distribution (running from a checkout)
        ours = "dev"
    return f"groundmap/{ours} {LIBRARY_IDENTIFIER}"


# ====================================================================== writing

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


def _parse_metadata(strings: dict[str, str], path, *, scale_given: bool) -> tuple[str, float | None, dict]:
    """Invert :func:`_metadata_strings`; values that are not JSON stay strings.

    A scale that is not a positive number is an error unless the caller
    gives one (``scale_given``), which then replaces it.
    """
    role = strings.get("role", "")
    mm_per_px = None
    if strings.get("mm_per_px") and not scale_given:
        try:
            mm_per_px = float(strings["mm_per_px"])
        except ValueError:
            mm_per_px = math.nan
        if not (math.isfinite(mm_per_px) and mm_per_px > 0):
            raise UserError(f"{path}: metadata record {METADATA_NAME!r} has mm_per_px="
                            f"{strings['mm_per_px']!r}, not a positive number; pass --mm-per-px")
    meta: dict = {}
    for key, text in strings.items():
        if key in ("role", "mm_per_px"):
            continue
        if key == "floor":
            meta[key] = text
            continue
        try:
            meta[key] = json.loads(text)
        except ValueError:
            meta[key] = text
    return role, mm_per_px, meta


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
        Bytes per zstd chunk. Small chunks bound what a crash can lose.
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
                 chunk_size: int = DEFAULT_CHUNK_SIZE, fsync: bool = False, mirror=None):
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
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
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

    def channel(self, topic: str, type_name: str) -> int:
        """The id of ``topic``'s channel, registered (with its type's schema) on first use.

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
        channel_id = self._writer.register_channel(topic, "cdr", self._schemas[type_name])
        self._channels[topic] = (channel_id, type_name)
        self._sequence[topic] = 0
        return channel_id

    def _write(self, topic: str, type_name: str, stamp_ns: int, data: bytes) -> None:
        channel_id = self.channel(topic, type_name)
        self._writer.add_message(channel_id, stamp_ns, data, stamp_ns, self._sequence[topic])
        self._sequence[topic] += 1
        if self._mirror is not None:
            self._mirror(topic, type_name, stamp_ns, data)

    def add_pose(self, topic: str, stamp_ns: int, pose: Pose, *, frame_id: str = POSE_FRAME_ID) -> None:
        """Write ``pose`` as a ``geometry_msgs/msg/PoseStamped`` (yaw as a quaternion about +z)."""
        stamp = int(stamp_ns)
        self._write(topic, ros_messages.POSE_STAMPED, stamp, self._codec.pose_stamped(stamp, pose, frame_id))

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
        """The ``rosbags`` class of a type of :data:`datasets.ros_messages.DEFINITIONS` (or of one of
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
    of a finished session.
    """

    def __init__(self, path, **options):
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
    with atomic_path(path) as tmp:
        with SessionWriter(tmp, role=session.role, mm_per_px=session.mm_per_px, meta=session.meta,
                           **options) as writer:
            for frame in session.frames:
                writer.add(frame)
    return path


# ====================================================================== reading

@dataclass
class TopicInfo:
    """One channel of a bag: topic, schema, encoding, message count and what groundmap makes of it."""

    topic: str
    schema_name: str
    message_encoding: str
    count: int = 0
    kind: str | None = None  # "image", "pose" or None

    def to_dict(self) -> dict:
        return {"topic": self.topic, "type": self.schema_name, "encoding": self.message_encoding,
                "count": self.count, "kind": self.kind}


@dataclass
class RawMessage:
    topic: str
    log_time: int
    data: bytes


@dataclass
class Bag:
    """What a walk over a bag found, before any message is decoded.

    Attributes
    ----------
    path : Path
        The file or rosbag2 folder given.
    files : list of Path
        The ``.mcap`` files read, in order.
    profile : str
        The MCAP header's profile (``"ros2"`` for ROS 2 bags).
    topics : dict of str to TopicInfo
    metadata : dict of str to dict
        Metadata records by name.
    messages : list of RawMessage
        Messages of the image and pose topics, in file order.
    damage : list of (Path, Damage)
        Unreadable stretches.
    complete : bool
        Every file was finished by its writer (footer present).
    file_roles : dict of str to str
        The role in each file's ``groundmap`` metadata record, by file name
        (a rosbag2 folder whose files disagree mixes sessions).
    """

    path: Path
    files: list[Path]
    profile: str = ""
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    metadata: dict[str, dict] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    damage: list[tuple[Path, Damage]] = field(default_factory=list)
    complete: bool = True
    orphans: int = 0  # messages whose channel record was lost
    file_roles: dict[str, str] = field(default_factory=dict)

    @property
    def lost_bytes(self) -> int:
        return sum(d.length for _, d in self.damage)


def _natural_key(path: Path):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


def bag_files(path) -> list[Path]:
    """The ``.mcap`` files of a session: the file itself, or those of a rosbag2 folder.

    A folder is a rosbag2 bag only when it holds ``metadata.yaml``: a plain
    folder of recordings (a survey beside its queries) must not be read as
    one session.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.mcap"), key=_natural_key)
        if not (path / ROSBAG2_METADATA).is_file():
            if files:
                names = ", ".join(f.name for f in files)
                raise UserError(f"{path}: not a rosbag2 folder (no {ROSBAG2_METADATA}); it holds {names}: "
                                f"give one of them, e.g. {files[0]}")
            raise UserError(f"{path}: a folder without {ROSBAG2_METADATA} and no .mcap file; "
                            "give a .mcap file or a rosbag2 folder")
        if not files:
            other = sorted(p.name for p in path.iterdir() if p.suffix in (".db3", ".zstd", ".bag"))
            hint = (f" (found {', '.join(other)}: convert the bag to MCAP storage, e.g. "
                    "`rosbags-convert` or `ros2 bag convert`)") if other else ""
            raise UserError(f"{path}: folder holds no .mcap file{hint}")
        return files
    if not path.exists():
        raise UserError(f"{path}: no such file or folder")
    return [path]


def load_bag(path) -> Bag:
    """Walk every record of a bag and keep what a session needs.

    Parameters
    ----------
    path : path-like
        ``.mcap`` file or rosbag2 folder.

    Raises
    ------
    UserError
        File missing, empty or not MCAP.
    """
    bag = Bag(Path(path), bag_files(path))
    for file in bag.files:
        _walk_file(bag, file)
    return bag


def _walk_file(bag: Bag, file: Path) -> None:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    kinds: dict[int, str | None] = {}
    # Messages met before their channel (whose chunk was damaged) wait for the summary's copy of it.
    waiting: list[Message] = []

    def keep(message: Message) -> None:
        channel = channels[message.channel_id]
        bag.topics[channel.topic].count += 1
        if kinds[message.channel_id]:
            bag.messages.append(RawMessage(channel.topic, message.log_time, bytes(message.data)))

    with McapScan(file) as scan:
        for record in scan.records():
            if isinstance(record, Message):
                if record.channel_id in channels:
                    keep(record)
                else:
                    waiting.append(record)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if record.id in channels:
                    continue
                schema = schemas.get(record.schema_id)
                name = schema.name if schema is not None else ""
                channels[record.id] = record
                kinds[record.id] = kind_of(name)
                bag.topics.setdefault(record.topic, TopicInfo(record.topic, name, record.message_encoding,
                                                              kind=kind_of(name)))
            elif isinstance(record, Metadata):
                bag.metadata.setdefault(record.name, dict(record.metadata))
                if record.name == METADATA_NAME:
                    bag.file_roles[file.name] = record.metadata.get("role", "")
            elif isinstance(record, Header):
                bag.profile = bag.profile or record.profile
        bag.damage.extend((file, d) for d in scan.damage)
        bag.complete = bag.complete and scan.complete
    for message in waiting:
        if message.channel_id in channels:
            keep(message)
        else:
            bag.orphans += 1


@dataclass
class ReadReport:
    """How a session was read out of a bag: what was skipped and why."""

    image_topic: str | None = None
    pose_topic: str | None = None
    images: int = 0
    bad_images: list[str] = field(default_factory=list)
    poses: int = 0
    bad_poses: list[str] = field(default_factory=list)
    unpaired: int = 0
    pose_stamps: list[int] = field(default_factory=list)  # in log-time order
    mm_per_px_source: str = "none"  # "argument", "metadata" or "none"


def _choose_topic(bag: Bag, kind: str, wanted: str | None, option: str) -> str | None:
    """The topic of ``kind``: the one asked for, else the only one there is."""
    label = "image" if kind == "image" else "pose"
    if wanted is not None:
        info = bag.topics.get(wanted)
        if info is None:
            raise UserError(f"{bag.path}: no topic {wanted!r}; topics: "
                            f"{', '.join(sorted(bag.topics)) or 'none'}")
        if info.kind != kind:
            raise UserError(f"{bag.path}: topic {wanted!r} has type {info.schema_name or '(no schema)'}, "
                            f"not a supported {label} type")
        return wanted
    found = sorted(t for t, info in bag.topics.items() if info.kind == kind)
    if len(found) > 1:
        raise UserError(f"{bag.path}: several {label} topics ({', '.join(found)}); "
                        f"pass {option} to choose one")
    return found[0] if found else None


def _check_encoding(bag: Bag, topic: str) -> None:
    info = bag.topics[topic]
    why = unsupported_encoding(info.schema_name, info.message_encoding)
    if why:
        raise UserError(f"{bag.path}: topic {topic}: {why}")


def _describe_topics(bag: Bag) -> str:
    return ", ".join(f"{t} ({i.schema_name or 'no schema'})" for t, i in sorted(bag.topics.items())) or "none"


def session_from_bag(bag: Bag, *, mm_per_px: float | None = None, image_topic: str | None = None,
                     pose_topic: str | None = None, require_poses: bool = True) -> tuple[Session, ReadReport]:
    """Decode a walked bag into a :class:`Session` and a report of what was skipped.

    See :func:`read_session` for the parameters. Nothing is warned here; the
    caller decides how to tell the user (``read_session`` warns,
    ``groundmap doctor`` reports).
    """
    report = ReadReport()
    report.image_topic = _choose_topic(bag, "image", image_topic, "--image-topic")
    if report.image_topic is None:
        raise UserError(f"{bag.path}: no image topic of a supported type "
                        f"(sensor_msgs/msg/CompressedImage, sensor_msgs/msg/Image, foxglove.CompressedImage, "
                        f"foxglove.RawImage); topics: {_describe_topics(bag)}")
    report.pose_topic = _choose_topic(bag, "pose", pose_topic, "--pose-topic")
    if report.pose_topic is None and require_poses:
        raise UserError(f"{bag.path}: images on {report.image_topic} but no pose topic of a supported type "
                        f"(geometry_msgs/msg/PoseStamped, nav_msgs/msg/Odometry, foxglove.PoseInFrame); "
                        f"topics: {_describe_topics(bag)}")
    _check_encoding(bag, report.image_topic)
    if report.pose_topic:
        _check_encoding(bag, report.pose_topic)

    role, meta_scale, meta = "", None, {}
    if METADATA_NAME in bag.metadata:
        role, meta_scale, meta = _parse_metadata(bag.metadata[METADATA_NAME], bag.path,
                                                 scale_given=mm_per_px is not None)
    if mm_per_px is not None:
        if not (np.isfinite(mm_per_px) and mm_per_px > 0):
            raise UserError(f"--mm-per-px {mm_per_px}: must be a positive number")
        report.mm_per_px_source = "argument"
    elif meta_scale is not None:
        mm_per_px, report.mm_per_px_source = meta_scale, "metadata"

    images = _decode_topic(bag, report.image_topic, report.bad_images)
    poses = _decode_topic(bag, report.pose_topic, report.bad_poses) if report.pose_topic else []
    report.images, report.poses = len(images), len(poses)
    report.pose_stamps = [stamp for stamp, _ in poses]
    if not images:
        raise UserError(f"{bag.path}: topic {report.image_topic} holds no readable image"
                        + (f" ({report.bad_images[0]})" if report.bad_images else ""))
    if require_poses and not poses:
        raise UserError(f"{bag.path}: topic {report.pose_topic} holds no readable pose"
                        + (f" ({report.bad_poses[0]})" if report.bad_poses else ""))

    pair = _pairing(poses)
    frames = []
    for index, (stamp, image) in enumerate(images):
        pose = pair(stamp)
        report.unpaired += pose is None
        frames.append(Frame(index=index, stamp_ns=stamp, image=image, pose=pose))
    if require_poses and report.unpaired == len(frames):
        raise UserError(f"{bag.path}: no image on {report.image_topic} has a pose on {report.pose_topic} "
                        f"within {PAIR_TOLERANCE_NS / 1e6:g} ms of its header stamp; "
                        "check the stamps or pass other topics")
    return Session(frames=frames, mm_per_px=mm_per_px, role=role, meta=meta), report


def topic_poses(bag: Bag, topic: str) -> list[tuple[int, Pose]]:
    """``(stamp_ns, pose)`` of every readable message of a pose topic (e.g. the robot's odometry),
    in log-time order; undecodable messages are skipped with a warning.

    Raises
    ------
    UserError
        No such topic, or not of a pose type.
    """
    _choose_topic(bag, "pose", topic, "--odometry-topic")
    _check_encoding(bag, topic)
    bad: list[str] = []
    poses = _decode_topic(bag, topic, bad)
    if bad:
        warnings.warn(f"{bag.path}: skipped {len(bad)} undecodable message(s) of {topic}; first: {bad[0]}",
                      SessionWarning, stacklevel=2)
    return poses


def _decode_topic(bag: Bag, topic: str, bad: list[str]) -> list[tuple[int, object]]:
    """Decode one topic's messages in log-time order (stable: file order breaks ties).

    Returns ``(stamp_ns, image or Pose)`` pairs; the stamp is the header
    stamp, or the log time where a writer left the header stamp at zero.
    """
    info = bag.topics[topic]
    decode = decoder_for(info.schema_name, info.message_encoding)
    messages = sorted((m for m in bag.messages if m.topic == topic), key=lambda m: m.log_time)
    out = []
    for position, message in enumerate(messages):
        try:
            decoded = decode(message.data)
        except MessageError as exc:
            bad.append(f"{topic} message {position} (log time {message.log_time} ns): {exc}")
            continue
        stamp = decoded.stamp_ns or message.log_time
        out.append((stamp, decoded.image if isinstance(decoded, DecodedImage) else decoded.pose))
    return out


def _pairing(poses: list[tuple[int, Pose]]):
    """A function mapping an image stamp to the pose nearest in stamp, or None beyond the tolerance."""
    ordered = sorted(poses, key=lambda sp: sp[0])
    stamps = [s for s, _ in ordered]

    def pose_at(stamp: int) -> Pose | None:
        i = bisect.bisect_left(stamps, stamp)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(stamps) and abs(stamps[j] - stamp) <= PAIR_TOLERANCE_NS:
                if best is None or abs(stamps[j] - stamp) < abs(stamps[best] - stamp):
                    best = j
        return ordered[best][1] if best is not None else None

    return pose_at


def mixed_roles(bag: Bag) -> str:
    """``""`` when the bag's files agree on their role, else a description such as ``a.mcap: survey, ...``."""
    if len(set(bag.file_roles.values())) < 2:
        return ""
    return ", ".join(f"{name}: {role or 'none'}" for name, role in bag.file_roles.items())


def warn_about(bag: Bag, report: ReadReport) -> None:
    """Tell the user (``warnings.warn``) what reading this bag lost or skipped."""
    mixed = mixed_roles(bag)
    if mixed:
        warnings.warn(f"{bag.path}: its files are different sessions ({mixed}); read as one session",
                      SessionWarning, stacklevel=3)
    if bag.damage:
        first = bag.damage[0][1]
        warnings.warn(f"{bag.path}: {len(bag.damage)} damaged or missing part(s), {bag.lost_bytes} bytes "
                      f"unreadable ({first.describe()}); read {report.images} image(s) from what is intact",
                      SessionWarning, stacklevel=3)
    elif not bag.complete:
        warnings.warn(f"{bag.path}: the writer did not finish the file (no footer: killed or crashed?); "
                      f"read {report.images} image(s); frames still in its unwritten last chunk are lost "
                      "(`groundmap recover` makes a finished copy)", SessionWarning, stacklevel=3)
    if bag.orphans:
        warnings.warn(f"{bag.path}: {bag.orphans} message(s) skipped: their channel record was lost",
                      SessionWarning, stacklevel=3)
    for bad, what in ((report.bad_images, "image"), (report.bad_poses, "pose")):
        if bad:
            warnings.warn(f"{bag.path}: skipped {len(bad)} undecodable {what} message(s); first: {bad[0]}",
                          SessionWarning, stacklevel=3)
    if report.pose_topic and report.unpaired:
        warnings.warn(f"{bag.path}: {report.unpaired} image(s) have no pose on {report.pose_topic} within "
                      f"{PAIR_TOLERANCE_NS / 1e6:g} ms; their pose is None", SessionWarning, stacklevel=3)


def read_session(path, *, mm_per_px: float | None = None, image_topic: str | None = None,
                 pose_topic: str | None = None, require_poses: bool = True) -> Session:
    """Read a session from an MCAP file or a rosbag2 folder, whoever wrote it.

    Parameters
    ----------
    path : path-like
        ``.mcap`` file or rosbag2 folder (``metadata.yaml`` + ``.mcap`` files).
    mm_per_px : float, optional
        Scale; overrides the file's ``groundmap`` metadata. None when neither
        says.
    image_topic, pose_topic : str, optional
        Topics to use; by default the only image topic and the only pose
        topic of a supported type.
    require_poses : bool
        When True (the default) a bag without any usable pose is an error.

    Returns
    -------
    Session
        Frames in log-time (file) order with ``index`` = position; images that
        have no pose within :data:`PAIR_TOLERANCE_NS` get ``pose=None``.

    Raises
    ------
    UserError
        Missing, empty or non-MCAP file; no or ambiguous topics; unsupported
        encoding; no readable image; no poses when required.

    Warns
    -----
    SessionWarning
        A truncated or damaged file (what is intact is read), undecodable
        messages (skipped), images without a pose.
    """
    bag = load_bag(path)
    session, report = session_from_bag(bag, mm_per_px=mm_per_px, image_topic=image_topic,
                                       pose_topic=pose_topic, require_poses=require_poses)
    warn_about(bag, report)
    return session
