"""Argument types shared by every ``groundmap`` sub-command: one wording for one mistake."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

#: Sessions are named one way in every command: the positional SESSION where any session will do
#: (info, doctor, recover, track), an option named by its role where the role matters
#: (--survey, --queries, --offmap); every one is a file or folder as this says.
SESSION_HELP = ".mcap file or rosbag2 folder (one with metadata.yaml)"
#: What ``--mm-per-px`` means where a session is read.
SCALE_HELP = "scale of the images (overrides the file's metadata)"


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


def _bounded(kind, accepts, must: str, doc: str):
    """An argument type: ``kind`` of the text, refused with ``'TEXT' must ...`` unless ``accepts`` it."""
    def parse(text: str):
        value = _number(text, kind)
        if not accepts(value):
            raise argparse.ArgumentTypeError(f"{text!r} must {must}")
        return value

    parse.__doc__ = doc
    return parse


positive = _bounded(float, lambda v: v > 0, "be a positive number", "A number > 0.")
non_negative = _bounded(float, lambda v: v >= 0, "be a number >= 0", "A number >= 0.")
non_negative_int = _bounded(int, lambda v: v >= 0, "be a whole number >= 0", "A whole number >= 0.")
fraction = _bounded(float, lambda v: 0.0 <= v <= 1.0, "lie in [0, 1]", "A number in [0, 1].")
jpeg_quality = _bounded(int, lambda v: 1 <= v <= 100, "be a whole number from 1 to 100",
                        "A JPEG quality, a whole number 1..100.")
port = _bounded(int, lambda v: 0 <= v <= 65535, "be a TCP port from 0 (any free one) to 65535",
                "A TCP port, 0 (any free one) to 65535.")
count = _bounded(int, lambda v: v >= 1, "be at least 1", "A whole number >= 1.")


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

    add_camera_extrinsics_option(
        parser, help="base_link -> the camera's optical frame (metres, quaternion), for a robot's bag without it on "
                     "/tf_static (default: /tf_static's, else the camera straight over base_link with the image top "
                     "forward)")
    parser.add_argument("--max-pose-gap-ms", type=positive, default=None,
                        help="pictures between two pose samples further apart than this get no pose; poses are "
                             f"interpolated in SE(2) at each picture's stamp (default: {DEFAULT_MAX_POSE_GAP_MS:g})")


def add_topic_options(parser: argparse.ArgumentParser, *, scale_help: str = SCALE_HELP) -> None:
    """``--mm-per-px``, the topics and the frame options of a command that reads a session."""
    add_mm_per_px_option(parser, help=scale_help)
    add_image_topic_option(parser)
    add_pose_topic_option(parser)
    add_frame_options(parser)


# ---------------------------------------------------------------- options more than one command takes
# Each is defined here once; a command passes its own ``help`` only where the option means more there.

def add_out_option(parser, *, help: str, required: bool = True, metavar: str | None = None,
                   default: Path | None = None) -> None:
    """``--out PATH``: the file or folder a command writes."""
    parser.add_argument("--out", type=Path, required=required, default=default, metavar=metavar, help=help)


def add_force_option(parser, *, help: str = "overwrite --out if it exists") -> None:
    """``--force``: write over an earlier output (never over an input)."""
    parser.add_argument("--force", action="store_true", help=help)


def add_quiet_option(parser, *, help: str = "no progress bars") -> None:
    """``--quiet``: no progress bars (``--progress`` is added beside it for every command that has it)."""
    parser.add_argument("--quiet", action="store_true", help=help)


def add_json_option(parser, *, help: str = "print one JSON object") -> None:
    """``--json``: the command's answer as one JSON object on stdout."""
    parser.add_argument("--json", action="store_true", help=help)


def add_mm_per_px_option(parser, *, help: str = SCALE_HELP, metavar: str | None = None) -> None:
    """``--mm-per-px``: floor millimetres per image pixel."""
    parser.add_argument("--mm-per-px", type=positive, default=None, metavar=metavar, help=help)


def add_image_topic_option(parser, *, help: str = "image topic to use when the bag has several") -> None:
    """``--image-topic``: which image topic of a bag to read."""
    parser.add_argument("--image-topic", default=None, help=help)


def add_pose_topic_option(parser, *, help: str = "pose topic to use when the bag has several") -> None:
    """``--pose-topic``: which pose topic of a bag to read."""
    parser.add_argument("--pose-topic", default=None, help=help)


def add_camera_extrinsics_option(parser, *, help: str) -> None:
    """``--camera-extrinsics "X Y Z QX QY QZ QW"``: base_link -> the camera's optical frame."""
    parser.add_argument("--camera-extrinsics", type=camera_extrinsics, default=None, metavar="'X Y Z QX QY QZ QW'",
                        help=help)


def add_image_format_options(parser, *, default: str, help: str, jpeg_default: int = 95,
                             jpeg_help: str = "JPEG quality 1-100 (default: 95)",
                             jpeg_metavar: str | None = None) -> None:
    """``--format`` (``args.image_format``) and ``--jpeg-quality``: how pictures are written."""
    parser.add_argument("--format", dest="image_format", choices=("png", "jpeg"), default=default, help=help)
    parser.add_argument("--jpeg-quality", type=jpeg_quality, default=jpeg_default, metavar=jpeg_metavar,
                        help=jpeg_help)


def add_role_option(parser, *, default: str | None, help: str) -> None:
    """``--role survey|queries``: what a written session is for."""
    parser.add_argument("--role", choices=("survey", "queries"), default=default, help=help)


def add_survey_option(parser, *, help: str, required: bool = False) -> None:
    """``--survey SESSION``: the survey session a map is built from."""
    parser.add_argument("--survey", type=Path, required=required, default=None, metavar="SESSION", help=help)


def add_queries_option(parser, *, help: str) -> None:
    """``--queries SESSION``: a query session with true poses."""
    parser.add_argument("--queries", type=Path, default=None, metavar="SESSION", help=help)


def add_method_option(parser, *, default: str | None, help: str) -> None:
    """``--method NAME``: one registered method."""
    parser.add_argument("--method", default=default, help=help)


def add_map_option(parser, *, help: str) -> None:
    """``--map FILE`` (``args.map_file``): a map file from ``groundmap map build``."""
    parser.add_argument("--map", required=True, type=Path, dest="map_file", help=help)


def add_methods_and_crops_options(parser, *, methods_help: str, crops_help: str) -> None:
    """``--methods A,B`` and ``--crops HxW,...``: the methods and query crops of a measured run."""
    parser.add_argument("--methods", type=names, default=None, metavar="A,B", help=methods_help)
    parser.add_argument("--crops", type=names, default=None, metavar="HxW,...", help=crops_help)


def add_settings_option(parser, *, help: str, metavar: str = "KEY=VALUE") -> None:
    """``--set KEY=VALUE`` (repeatable, ``args.settings``): config fields of a method."""
    parser.add_argument("--set", action="append", default=[], metavar=metavar, dest="settings", help=help)


def add_scheduler_option(parser, *, help: str) -> None:
    """``--scheduler ADDRESS``: a Dask scheduler to run the work on."""
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None, help=help)


def add_camera_size_options(parser, *, what: str = "") -> None:
    """``--width`` and ``--height``: the picture size to ask a camera for."""
    parser.add_argument("--width", type=count, default=320, help=f"{what}width to ask for (default: 320)")
    parser.add_argument("--height", type=count, default=240, help=f"{what}height to ask for (default: 240)")


def add_radius_px_option(parser, *, default: float | None, help: str) -> None:
    """``--radius-px``: a search window's radius in map pixels."""
    parser.add_argument("--radius-px", type=positive, default=default, help=help)


def add_tum_option(parser, *, help: str, metavar: str | None = None) -> None:
    """``--tum FILE``: also write poses as a TUM trajectory (base_link in frame map)."""
    parser.add_argument("--tum", type=Path, default=None, metavar=metavar, help=help)


def add_grid_size_options(parser, *, columns_help: str, stops_help: str) -> None:
    """``--columns`` and ``--stops``: the size of a survey grid."""
    parser.add_argument("--columns", type=count, default=None, help=columns_help)
    parser.add_argument("--stops", type=count, default=None, help=stops_help)
