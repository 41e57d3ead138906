"""``groundmap record``, ``info``, ``doctor`` and ``recover``: the session commands."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..datasets._outputs import check_output
from ..datasets._plan import SurveyPlan
from ..errors import UserError
from ._grid_options import add_grid_option, check_grid_count, path_meta
from ._info import register_info
from ._options import (
    SESSION_HELP,
    add_camera_size_options,
    add_force_option,
    add_grid_size_options,
    add_image_format_options,
    add_json_option,
    add_mm_per_px_option,
    add_out_option,
    add_quiet_option,
    add_role_option,
    add_topic_options,
    count,
    positive,
)

#: How to find a camera's scale, for the refusal to guess it.
MEASURE_SCALE = ("photograph a ruler lying on the floor and divide its length in mm by its length in "
                 "pixels, or use camera height / focal length in pixels (docs/your-robot.md)")


def register(subparsers) -> None:
    """Add ``record``, ``info``, ``doctor`` and ``recover`` to the ``groundmap`` parser."""
    _register_record(subparsers)
    register_info(subparsers)
    _register_doctor(subparsers)
    _register_recover(subparsers)


# ---------------------------------------------------------------- record

def _add_recording_options(parser: argparse.ArgumentParser) -> None:
    out = parser.add_argument_group("output")
    add_out_option(out, help="MCAP file to write")
    add_force_option(out)
    add_role_option(out, default="survey", help="what the session is for (default: survey)")
    add_mm_per_px_option(out, help="floor millimetres per image pixel of your camera (required: measure it with a "
                                   "ruler shot, see docs/your-robot.md)")
    add_image_format_options(out, default="jpeg", help="image compression in the file (default: jpeg)")
    out.add_argument("--floor", default=None, help="name of the floor, stored in the metadata")
    add_quiet_option(out)

    plan = parser.add_argument_group("survey plan (nominal pose of each stop, taken column by column; "
                                     "not with --poses)")
    defaults = SurveyPlan()
    add_grid_size_options(plan, columns_help=f"columns of the grid (default: {defaults.columns})",
                          stops_help=f"stops per column (default: {defaults.stops})")
    plan.add_argument("--column-step-mm", type=positive, default=None,
                      help=f"spacing of columns along x (default: {defaults.column_step_mm:g})")
    plan.add_argument("--stop-step-mm", type=positive, default=None,
                      help=f"spacing of stops along y (default: {defaults.stop_step_mm:g})")

    when = parser.add_argument_group("trigger")
    when.add_argument("--trigger", choices=("enter", "interval", "every-frame"), default="enter",
                      help="take a frame on Enter at each stop, every --every seconds, or every frame the "
                           "source gives (default: enter for a camera, every-frame for images and video)")
    when.add_argument("--every", type=positive, default=1.0, metavar="SECONDS",
                      help="seconds between frames for --trigger interval (default: 1)")
    when.add_argument("--frames", type=count, default=None,
                      help="stop after this many frames (default: the plan's columns × stops)")


def _register_record(subparsers) -> None:
    parser = subparsers.add_parser(
        "record", help="record a session into an MCAP file",
        description="Record a session (images + poses) into an MCAP file that ROS 2 tools, Foxglove "
                    "and rosbags read. Frames are written as they come: a killed recording keeps "
                    "what was flushed, Ctrl-C finishes the file.")
    sources = parser.add_subparsers(dest="source", metavar="SOURCE", required=True)

    camera = sources.add_parser("camera", help="a V4L2/USB camera",
                                description="Record from a camera through OpenCV (V4L2 on Linux).")
    camera.add_argument("device", nargs="?", default="0",
                        help="device index (0), path (/dev/video2) or, with --api images, "
                             "an image-sequence pattern such as frames_%%04d.png (default: 0)")
    camera.add_argument("--api", choices=("auto", "v4l2", "any", "images"), default="auto",
                        help="OpenCV capture back end (default: auto = V4L2 on Linux)")
    add_camera_size_options(camera)
    _add_recording_options(camera)
    camera.set_defaults(func=_record_handler)

    images = sources.add_parser("images", help="a folder or glob of image files",
                                description="Record from image files, in natural order.")
    images.add_argument("path", metavar="IMAGES", help="folder of images or a glob such as 'shots/*.png'")
    images.add_argument("--poses", type=Path, default=None,
                        help="CSV with columns file,x_m,y_m[,yaw][,stamp_ns] giving each image's pose; the "
                             "images are then a free path unless --grid (default: the plan's nominal poses)")
    add_grid_option(images, help="with --poses: the images are a grid of C columns of S stops, taken column by "
                                 "column (default: a free path)")
    _add_recording_options(images)
    images.set_defaults(func=_record_handler, trigger="every-frame")

    video = sources.add_parser("video", help="a video file", description="Record from a video file.")
    video.add_argument("path", type=Path, metavar="VIDEO", help="video file (anything OpenCV's FFMPEG reads)")
    _add_recording_options(video)
    video.set_defaults(func=_record_handler, trigger="every-frame")

    _register_synthetic(sources)


def _register_synthetic(sources) -> None:
    """``record synthetic``: the simulated robot (datasets.synthetic)."""
    from . import _synthetic as synthetic

    parser = sources.add_parser("synthetic", help="the simulated robot on a synthetic floor",
                                description="Simulate the thesis's survey and query sessions "
                                            "on a synthetic floor.")
    synthetic.add_arguments(parser)
    parser.set_defaults(func=synthetic.run)


def _inputs_of(args) -> list:
    """The files a ``record`` reads: the video, the images and their pose CSV, a camera's device or pattern."""
    from ..datasets._sources import list_images

    if args.source == "camera":
        return [args.device] if not args.device.isdigit() else []
    if args.source == "images":
        return list_images(args.path) + ([args.poses] if args.poses else [])
    return [args.path]


def _source_for(args):
    from ..datasets._sources import CameraSource, ImageFolderSource, VideoSource, parse_device

    if args.source == "camera":
        return CameraSource(parse_device(args.device), api=args.api, width=args.width, height=args.height)
    if args.source == "images":
        return ImageFolderSource(args.path, args.poses)
    return VideoSource(args.path)


_PLAN_OPTIONS = ("columns", "stops", "column_step_mm", "stop_step_mm")


def _plan(args) -> SurveyPlan | None:
    """The nominal grid of a recording without poses; None for posed images (their poses are the truth)."""
    given = [f"--{name.replace('_', '-')}" for name in _PLAN_OPTIONS if getattr(args, name) is not None]
    if getattr(args, "poses", None) is not None:
        if given:
            raise UserError(f"{given[0]}: the images' poses come from --poses; say the grid they were taken on "
                            "with --grid CxS, or leave it out for a free path")
        return None
    if args.source == "images" and not given:
        return None   # pictures without poses: a free path without poses, never a guessed grid
    defaults = SurveyPlan()
    return SurveyPlan(*(getattr(args, name) if getattr(args, name) is not None else getattr(defaults, name)
                        for name in _PLAN_OPTIONS))


def _path_meta(args, plan: SurveyPlan | None) -> dict:
    """Grid or free path: posed images are a free path unless ``--grid``, pictures without poses or plan a
    free path without poses; nominal poses are the plan's grid."""
    grid = getattr(args, "grid", None)
    if getattr(args, "poses", None) is None:
        if grid is not None:
            raise UserError("--grid: goes with --poses (without poses the frames take the plan's grid: "
                            "give --columns and --stops)")
        if plan is None:
            if args.role == "queries":
                raise UserError("--role queries: pictures without --poses have no true pose to score a query "
                                "against; give --poses CSV (file,x_m,y_m[,yaw]) or record them as a survey")
            return {"path": "free"}
        return {}
    return path_meta(grid)


def _record_handler(args) -> int:
    from ..datasets._recorder import Trigger, record

    if args.mm_per_px is None:
        raise UserError(f"--mm-per-px: the scale of the camera is not known and groundmap will not guess it; "
                        f"{MEASURE_SCALE}")
    check_output(args.out, force=args.force, inputs=_inputs_of(args))
    plan = _plan(args)
    trigger = Trigger(args.trigger, args.every)
    meta = {"floor": args.floor} if args.floor else {}
    meta.update(_path_meta(args, plan))
    with _source_for(args) as source:
        if meta.get("grid"):
            check_grid_count(args.grid, len(source), str(args.poses))
        pictures = len(source) if args.source == "images" and args.trigger == "every-frame" else None
        print(f"groundmap: recording from {source.description} into {args.out}", file=sys.stderr)
        result = record(source, args.out, plan=plan, trigger=trigger, role=args.role,
                        mm_per_px=args.mm_per_px, max_frames=args.frames, image_format=args.image_format,
                        jpeg_quality=args.jpeg_quality, meta=meta, progress=not args.quiet)
    why = {"plan": "plan complete" if plan is not None else "every frame asked for",
           "source": "the source ran out", "input": "input ended", "interrupt": "stopped by Ctrl-C"}[result.stopped_by]
    if pictures is not None and pictures > result.frames and result.stopped_by != "interrupt":
        why += f"; {pictures - result.frames} of the {pictures} pictures left out"
    print(f"groundmap: wrote {result.frames}/{result.planned} frames to {args.out} ({why})", file=sys.stderr)
    return 130 if result.stopped_by == "interrupt" else 0


# ---------------------------------------------------------------- doctor / recover

def _register_doctor(subparsers) -> None:
    parser = subparsers.add_parser(
        "doctor", help="check a session for problems",
        description="Validate a session: schemas, decodable images, poses present and paired, stamps "
                    "increasing, scale known. Exit 0 when sound, 1 when problems were found, 2 when "
                    "the file cannot be read.")
    parser.add_argument("path", type=Path, metavar="SESSION", help=SESSION_HELP)
    add_json_option(parser, help="print the report as one JSON object")
    add_topic_options(parser)
    parser.set_defaults(func=_doctor_handler)


def _doctor_handler(args) -> int:
    from ..datasets._doctor import diagnose

    report = diagnose(args.path, mm_per_px=args.mm_per_px, image_topic=args.image_topic,
                      pose_topic=args.pose_topic, camera_extrinsics=args.camera_extrinsics,
                      max_pose_gap_ms=args.max_pose_gap_ms)
    print(json.dumps(report.to_dict()) if args.json else report.render())
    return 0 if report.sound else 1


def _register_recover(subparsers) -> None:
    parser = subparsers.add_parser(
        "recover", help="rewrite the intact part of a damaged MCAP file",
        description="Copy every intact record of a truncated or damaged MCAP file into a sound one. "
                    "Chunks are checked by CRC; a damaged chunk costs only its own messages.")
    parser.add_argument("path", type=Path, metavar="SESSION", help="damaged .mcap file")
    add_out_option(parser, help="sound .mcap file to write")
    add_force_option(parser)
    parser.set_defaults(func=_recover_handler)


def _recover_handler(args) -> int:
    from ..datasets._recover import recover

    check_output(args.out, force=args.force, inputs=[args.path])
    result = recover(args.path, args.out)
    print(result.render())
    return 0
