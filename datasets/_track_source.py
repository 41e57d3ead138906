"""What to track and what a track output names: a recorded session's frames, truth and odometry.

:func:`read_track_source` reads a session for a tracker (``groundmap track``,
the tracking table and the speed run's drive): its frames with their true
poses, if any, and the robot's odometry; :func:`named_pose_topic` reads which
pose topic a ``groundmap track`` output names as its floor poses.
"""

from __future__ import annotations

import json
import sys

from ..errors import UserError, cut_short
from ._ros_messages import ODOMETRY as ODOMETRY_TYPE
from ._session import Frame


def metadata_value(bag, key: str):
    """A value of the file's own ``groundmap`` metadata record (its strings hold JSON), or None."""
    from ._mcap_io import METADATA_NAME

    text = bag.metadata.get(METADATA_NAME, {}).get(key)
    try:
        return json.loads(text) if text else None
    except ValueError:
        return text


def named_pose_topic(bag) -> str | None:
    """The pose topic the file's own ``groundmap`` metadata names, if the file has it (a track output
    names its floor poses among its several pose topics)."""
    topic = metadata_value(bag, "pose_topic")
    return topic if isinstance(topic, str) and topic in bag.topics else None


def read_track_source(path, *, image_topic=None, pose_topic=None, odometry_topic=None, use_odometry=True,
                      camera_extrinsics=None, max_pose_gap_ms=None):
    """Frames of a recorded session with their true poses (if any), its odometry and a description.

    Parameters
    ----------
    path : path-like
        Session (``.mcap`` or rosbag2 folder).
    image_topic, pose_topic : str, optional
        As ``read_session``'s; ``pose_topic`` is the truth.
    odometry_topic : str, optional
        Default: the session's only ``nav_msgs/msg/Odometry`` topic, if any.
    use_odometry : bool
        False ignores the odometry.

    Returns
    -------
    frames : list of Frame
        Poses: the truth — ``pose_topic``, the only pose topic besides the
        odometry, or a simulated drive's ``meta["true_poses"]`` — or None.
    odometry : list of (int, Pose) or None
        As the camera's image-floor poses (:func:`datasets._mcap_io.topic_poses`).
    description : str
    meta : dict
        The session's ``groundmap`` metadata (a simulated drive's events), and ``mount``: the camera's
        mount the poses were read with (``camera_extrinsics``, ``/tf_static``'s or the default).
    """
    from ..errors import plain_warnings
    from ._mcap_io import load_bag, session_from_bag, topic_poses, warn_about

    with plain_warnings():
        bag = load_bag(path)
        odometry_topic = _odometry_topic(bag, odometry_topic) if use_odometry else None
        truth_topic = _truth_topic(bag, path, pose_topic, odometry_topic)
        session, report = session_from_bag(bag, image_topic=image_topic, pose_topic=truth_topic,
                                           require_poses=False, camera_extrinsics=camera_extrinsics,
                                           max_pose_gap_ms=max_pose_gap_ms)
        warn_about(bag, report)
        odometry, read = (topic_poses(bag, odometry_topic, camera_extrinsics=camera_extrinsics,
                                      camera_frame=_camera_frame(bag, report.image_topic))
                          if odometry_topic else (None, report))
    frames = session.frames
    truth = session.meta.get("true_poses")
    if truth is not None and pose_topic is None and len(truth) != len(frames):
        print(f"groundmap: warning: {cut_short(str(path), len(frames), len(truth))}; tracking it without "
              "the true poses (no errors reported)", file=sys.stderr)
        frames = [Frame(f.index, f.stamp_ns, f.image, None) for f in frames]
    elif truth is not None and pose_topic is None:
        from .synthetic._drive_sessions import true_pose_session

        frames = true_pose_session(session).frames   # a simulated drive: its frames' poses are odometry
    elif odometry_topic is not None and truth_topic == odometry_topic and pose_topic is None:
        frames = [Frame(f.index, f.stamp_ns, f.image, None) for f in frames]   # odometry is no truth
    if odometry is not None and len(odometry) < 2:
        raise UserError(f"{path}: odometry topic {odometry_topic} holds {len(odometry)} readable pose(s); "
                        "need at least two, or pass --no-odometry")
    mount = read.mount or report.mount or camera_extrinsics
    described = f"session {path} ({len(session)} frames" + (f", odometry {odometry_topic}" if odometry_topic else "")
    described += f"; {read.describe_reading()})" if read.pose_topic else ")"
    return frames, odometry, described, {**session.meta, "mount": mount}


def _truth_topic(bag, path, pose_topic: str | None, odometry_topic: str | None) -> str | None:
    """The pose topic read as the truth: the one asked for, else the only one besides the odometry (with none
    besides it, the odometry itself, which pairs the frames and is then dropped as no truth)."""
    if pose_topic is not None or odometry_topic is None:
        return pose_topic
    others = sorted(t for t, info in bag.topics.items() if info.kind == "pose" and t != odometry_topic)
    if len(others) > 1:
        raise UserError(f"{path}: several pose topics besides the odometry {odometry_topic} "
                        f"({', '.join(others)}); pass --pose-topic to choose the truth")
    return others[0] if others else odometry_topic


def _camera_frame(bag, image_topic: str | None) -> str:
    """The frame id of the pictures (the camera the mount on ``/tf_static`` leads to)."""
    from ._message_decoding import decoder_for

    info = bag.topics.get(image_topic) if image_topic else None
    first = next((m for m in bag.messages if m.topic == image_topic), None)
    if info is None or first is None:
        return ""
    try:
        return decoder_for(info.schema_name, info.message_encoding)(first.data).frame_id
    except ValueError:
        return ""


def _odometry_topic(bag, wanted: str | None) -> str | None:
    """The odometry topic: the one asked for, else the only ``nav_msgs/msg/Odometry`` topic, else none."""
    return wanted if wanted is not None else only_odometry_topic(bag, flag="--odometry-topic")


def only_odometry_topic(bag, *, flag: str) -> str | None:
    """The bag's only ``nav_msgs/msg/Odometry`` topic, None without one; with several, a UserError naming ``flag``."""
    found = sorted(t for t, info in bag.topics.items() if info.schema_name == ODOMETRY_TYPE)
    if len(found) > 1:
        raise UserError(f"{bag.path}: several odometry topics ({', '.join(found)}); pass {flag}")
    return found[0] if found else None
