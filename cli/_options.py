"""Argument types shared by every ``groundmap`` sub-command: one wording for one mistake."""

from __future__ import annotations

import argparse
import math

#: Sessions are named one way in every command: the positional SESSION where any session will do
#: (info, doctor, recover, track), an option named by its role where the role matters
#: (--survey, --queries, --offmap); every one is a file or folder as this says.
SESSION_HELP = ".mcap file or rosbag2 folder (one with metadata.yaml)"


def _number(text: str, kind=float):
    try:
        value = kind(text)
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def finite(text: str) -> float:
    """Any finite number."""
    return _number(text)


def positive(text: str) -> float:
    """A number > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def non_negative(text: str) -> float:
    """A number >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a number >= 0")
    return value


def non_negative_int(text: str) -> int:
    """A whole number >= 0."""
    value = _number(text, int)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a whole number >= 0")
    return value


def fraction(text: str) -> float:
    """A number in [0, 1]."""
    value = _number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} must lie in [0, 1]")
    return value


def jpeg_quality(text: str) -> int:
    """A JPEG quality, a whole number 1..100."""
    value = _number(text, int)
    if not 1 <= value <= 100:
        raise argparse.ArgumentTypeError(f"{text!r} must be a whole number from 1 to 100")
    return value


def port(text: str) -> int:
    """A TCP port, 0 (any free one) to 65535."""
    value = _number(text, int)
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} must be a TCP port from 0 (any free one) to 65535")
    return value


def count(text: str) -> int:
    """A whole number >= 1."""
    value = _number(text, int)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def names(text: str) -> list[str]:
    """A non-empty comma-separated list."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return items


def camera_extrinsics(text: str):
    """``--camera-extrinsics "x y z qx qy qz qw"``: base_link -> the camera's optical frame."""
    from ..datasets._frames import parse_mount
    from ..errors import UserError

    try:
        return parse_mount(text)
    except UserError as exc:
        raise argparse.ArgumentTypeError(str(exc).split(": ", 1)[-1]) from None


def add_frame_options(parser) -> None:
    """``--camera-extrinsics`` and ``--max-pose-gap-ms``, for every command that reads a robot's poses."""
    from ..datasets._session_poses import DEFAULT_MAX_POSE_GAP_MS

    parser.add_argument("--camera-extrinsics", type=camera_extrinsics, default=None, metavar="'X Y Z QX QY QZ QW'",
                        help="base_link -> the camera's optical frame (metres, quaternion), for a robot's bag "
                             "without it on /tf_static (default: /tf_static's, else the camera straight over "
                             "base_link with the image top forward)")
    parser.add_argument("--max-pose-gap-ms", type=positive, default=None,
                        help="pictures between two pose samples further apart than this get no pose; poses are "
                             f"interpolated in SE(2) at each picture's stamp (default: {DEFAULT_MAX_POSE_GAP_MS:g})")


def add_topic_options(parser: argparse.ArgumentParser) -> None:
    """``--mm-per-px``, the topics and the frame options of a command that reads a session."""
    parser.add_argument("--mm-per-px", type=positive, default=None,
                        help="scale of the images (overrides the file's metadata)")
    parser.add_argument("--image-topic", default=None,
                        help="image topic to use when the bag has several")
    parser.add_argument("--pose-topic", default=None,
                        help="pose topic to use when the bag has several")
    add_frame_options(parser)
