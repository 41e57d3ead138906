"""Decoding a walked bag into a :class:`Session`: topics chosen, messages decoded, images given poses.

The image and pose topics are picked by schema name (or as asked), decoded
(:mod:`datasets._message_decoding`), read as the camera's image-floor poses
by the bag's convention (:mod:`datasets._session_poses`: groundmap's own
``floor`` or a robot's REP 103 frames with the camera's mount), and
interpolated at each image's header stamp. What was skipped is reported,
and :func:`read_session` warns about it.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..errors import UserError
from ._bag_discovery import Bag, load_bag, mixed_roles
from ._frames import READING_FLOOR, Mount
from ._mcap_writer import METADATA_NAME
from ._message_decoding import MessageError, decoder_for, unsupported_encoding
from ._session import Frame, Pose, Session
from ._session_poses import Misses, PoseTrack, max_gap_ns, mount_from_bag, reading_of, standing, to_floor


class SessionWarning(UserWarning):
    """Something in a session was skipped or lost; the rest was read."""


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
        if key in ("role", "mm_per_px", "frames"):   # frames: how the poses were read, not the session's
            continue
        if key == "floor":
            meta[key] = text
            continue
        try:
            meta[key] = json.loads(text)
        except ValueError:
            meta[key] = text
    return role, mm_per_px, meta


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
    reading: str = READING_FLOOR    # how the poses are read (datasets.session_poses.reading_of)
    reading_why: str = ""
    mount: Mount | None = None      # the camera's mount, when the poses are base_link's
    misses: Misses = field(default_factory=Misses)
    max_gap_ns: int = 0

    def describe_reading(self) -> str:
        """One line: which reading the poses get, why, and the mount used."""
        line = f"poses read as {self.reading} ({self.reading_why})"
        return line + (f"; {self.mount.describe()}" if self.mount is not None else "")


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
                     pose_topic: str | None = None, require_poses: bool = True, camera_extrinsics: Mount | None = None,
                     max_pose_gap_ms: float | None = None) -> tuple[Session, ReadReport]:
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
    if role == "queries" and report.pose_topic and bag.topics[report.pose_topic].count == 0:
        require_poses = False     # a query list recorded without poses: locating it needs none

    images = decode_topic(bag, report.image_topic, report.bad_images)
    report.max_gap_ns = max_gap_ns(max_pose_gap_ms)
    poses = (floor_poses(bag, report.pose_topic, report, camera_extrinsics, camera_frame=images[0][1].frame_id
                         if images else "") if report.pose_topic else [])
    report.images, report.poses = len(images), len(poses)
    report.pose_stamps = [stamp for stamp, _ in poses]
    if not images:
        raise UserError(f"{bag.path}: topic {report.image_topic} holds no readable image"
                        + (f" ({report.bad_images[0]})" if report.bad_images else ""))
    if require_poses and not poses:
        raise UserError(f"{bag.path}: topic {report.pose_topic} holds no readable pose"
                        + (f" ({report.bad_poses[0]})" if report.bad_poses else
                           "; this needs a session with poses (record pictures with --poses, or the robot's "
                           "odometry on a pose topic)"))

    track = PoseTrack(poses, report.max_gap_ns)
    frames = []
    for index, (stamp, image) in enumerate(images):
        pose = track.at(stamp) if poses else None
        report.unpaired += pose is None
        frames.append(Frame(index=index, stamp_ns=stamp, image=image.image, pose=pose))
    report.misses = track.misses
    if require_poses and report.unpaired == len(frames):
        raise UserError(f"{bag.path}: no image on {report.image_topic} has a pose on {report.pose_topic}: "
                        f"{track.misses.describe(report.pose_topic, report.max_gap_ns)}; check the stamps, "
                        "pass other topics or a larger --max-pose-gap-ms")
    return Session(frames=frames, mm_per_px=mm_per_px, role=role, meta=meta), report


def topic_poses(bag: Bag, topic: str, *, camera_extrinsics: Mount | None = None,
                camera_frame: str = "") -> tuple[list[tuple[int, Pose]], ReadReport]:
    """``(stamp_ns, camera pose)`` of every readable message of a pose topic (e.g. the robot's odometry),
    in log-time order, read as :func:`floor_poses` reads them, with the report of that reading;
    undecodable messages are skipped with a warning.

    Raises
    ------
    UserError
        No such topic, or not of a pose type.
    """
    _choose_topic(bag, "pose", topic, "--odometry-topic")
    _check_encoding(bag, topic)
    report = ReadReport(pose_topic=topic)
    poses = floor_poses(bag, topic, report, camera_extrinsics, camera_frame=camera_frame)
    if report.bad_poses:
        warnings.warn(f"{bag.path}: skipped {len(report.bad_poses)} undecodable message(s) of {topic}; "
                      f"first: {report.bad_poses[0]}", SessionWarning, stacklevel=2)
    return poses, report


def floor_poses(bag: Bag, topic: str, report: ReadReport, camera_extrinsics: Mount | None = None, *,
                camera_frame: str = "") -> list[tuple[int, Pose]]:
    """A pose topic's messages as the camera's image-floor poses, by the bag's reading (noted in ``report``).

    The mount is ``camera_extrinsics`` when given, else ``/tf_static``'s
    ``base_link → camera_frame``, else the default one (a camera straight
    over ``base_link``); it is used only for poses of ``base_link``.
    """
    decoded = decode_topic(bag, topic, report.bad_poses)
    report.reading, report.reading_why = reading_of(bag.metadata.get(METADATA_NAME), decoded[0][1] if decoded else None)
    mount = camera_extrinsics or mount_from_bag(bag, camera_frame) or Mount()
    out = []
    for position, (stamp, message) in enumerate(decoded):
        try:
            out.append((stamp, to_floor(message, report.reading, mount)))
        except MessageError as exc:
            report.bad_poses.append(f"{topic} message {position} (stamp {stamp} ns): {exc}")
    if report.reading != READING_FLOOR and any(standing(m) for _, m in decoded):
        report.mount = mount
    return out


def decode_topic(bag: Bag, topic: str, bad: list[str]) -> list[tuple[int, object]]:
    """Decode one topic's messages in log-time order (stable: file order breaks ties).

    Returns ``(stamp_ns, DecodedImage or DecodedPose)`` pairs; the stamp is the
    header stamp, or the log time where a writer left the header stamp at zero.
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
        out.append((decoded.stamp_ns or message.log_time, decoded))
    return out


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
    if report.pose_topic and report.misses:
        warnings.warn(f"{bag.path}: {report.misses.describe(report.pose_topic, report.max_gap_ns)}; "
                      "their pose is None",
                      SessionWarning, stacklevel=3)


def read_session(path, *, mm_per_px: float | None = None, image_topic: str | None = None,
                 pose_topic: str | None = None, require_poses: bool = True, camera_extrinsics: Mount | None = None,
                 max_pose_gap_ms: float | None = None) -> Session:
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
    camera_extrinsics : Mount, optional
        ``base_link → camera`` for a robot's bag; default ``/tf_static``'s.
    max_pose_gap_ms : float, optional
        Pose samples further apart give the pictures between them no pose
        (default :data:`datasets._session_poses.DEFAULT_MAX_POSE_GAP_MS`).

    Returns
    -------
    Session
        Frames in log-time (file) order with ``index`` = position, each with
        the camera's image-floor pose interpolated at its stamp (None outside
        the poses' span or in a gap).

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
                                       pose_topic=pose_topic, require_poses=require_poses,
                                       camera_extrinsics=camera_extrinsics, max_pose_gap_ms=max_pose_gap_ms)
    warn_about(bag, report)
    return session
