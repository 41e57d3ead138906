"""``groundmap track``: follow a recorded session or a live camera through a map, optionally live in Foxglove."""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

from ..datasets._outputs import check_output, same_file
from ..datasets._track_source import ODOMETRY_TYPE, read_track_source
from ..errors import UserError
from ._options import (
    SESSION_HELP,
    add_camera_size_options,
    add_force_option,
    add_frame_options,
    add_image_topic_option,
    add_json_option,
    add_map_option,
    add_method_option,
    add_out_option,
    add_pose_topic_option,
    add_quiet_option,
    add_radius_px_option,
    add_tum_option,
    fraction,
    non_negative,
    non_negative_int,
    port,
)

CAMERA_PREFIX = "camera:"
HYPOTHESES, WINDOW = "hypotheses", "window"


def _description() -> str:
    """``track --help``'s description: what the trackers do and every topic --out carries."""
    from ..methods.tracking._writer import (
        ANNOTATIONS_TOPIC,
        CAMERA_POSE_TOPIC,
        GRID_TOPIC,
        HYPOTHESES_TOPIC,
        MAP_TOPIC,
        POSE_COV_TOPIC,
        POSE_PX_TOPIC,
        POSE_TOPIC,
    )

    return ("Follow frame after frame through the map. The default tracker (--tracker hypotheses) "
            "keeps a small bank of hypotheses, each moved by the robot's odometry (the session's "
            f"{ODOMETRY_TYPE} topic, or --odometry-topic; without one, the frames' own shift) and "
            "confirmed by a map match in a window of three standard deviations; when none is "
            "confirmed it searches the map globally for the best distinct candidates, keeps every "
            "one that passes the method's located threshold (copies on a repeated floor) until "
            "driving tells them apart, and reports a pose as confident only when no copy is left. "
            "--tracker window is the older single-answer tracker (constant-velocity prediction, "
            "tracking window, wide window, whole map). Writes --out as frames come, as a localizer "
            f"publishes (REP 105): {POSE_TOPIC} (geometry_msgs/msg/PoseStamped, base_link in frame "
            f"'map', metres, z up), {CAMERA_POSE_TOPIC} (the camera_optical_frame's pose in 'map'), "
            f"{POSE_COV_TOPIC} (geometry_msgs/msg/PoseWithCovarianceStamped), {HYPOTHESES_TOPIC} "
            "(geometry_msgs/msg/PoseArray), /tf (map -> odom at each confident pose; map -> base_link "
            "without odometry), /tf_static (base_link -> camera_optical_frame), "
            f"{GRID_TOPIC} (nav_msgs/msg/OccupancyGrid in 'map', latched), {POSE_PX_TOPIC} (the pose "
            f"in map pixels, frame 'map_px'), {MAP_TOPIC} (the map's gray mosaic, latched) and "
            f"{ANNOTATIONS_TOPIC} (foxglove_msgs/msg/ImageAnnotations over the map), stamped like the "
            "input frames; --live-view serves the same messages over the Foxglove WebSocket protocol.")


def _add_window_options(t) -> None:
    """The options of ``--tracker window``, the single-answer tracker."""
    from ..methods.tracking._tracker import (
        DEFAULT_MIN_CONFIDENCE,
        DEFAULT_MIN_SCORE_RATIO,
        DEFAULT_RADIUS_PX,
        DEFAULT_WIDE_RADIUS_PX,
    )

    window = t.add_argument_group("--tracker window")
    add_radius_px_option(window, default=DEFAULT_RADIUS_PX,
                         help="largest half-size of the tracking window in map pixels; the window is sized from "
                              f"the motion below that (default: {DEFAULT_RADIUS_PX:g})")
    window.add_argument("--wide-radius-px", type=non_negative, default=DEFAULT_WIDE_RADIUS_PX,
                        help="half-size of the wide window searched after a jump out of the tracking window, "
                             f"before the whole map; 0 = none (default: {DEFAULT_WIDE_RADIUS_PX:g})")
    window.add_argument("--min-confidence", type=fraction, default=DEFAULT_MIN_CONFIDENCE,
                        help="a windowed answer less confident than this falls back to a whole-map search "
                             f"(default: {DEFAULT_MIN_CONFIDENCE:g}, suited to the default method; the gray "
                             "methods' confidences are lower, try 0.02)")
    window.add_argument("--min-score-ratio", type=fraction, default=DEFAULT_MIN_SCORE_RATIO,
                        help="a windowed answer scoring below this share of the previous answer's score falls "
                             f"back to a whole-map search (default: {DEFAULT_MIN_SCORE_RATIO:g})")
    window.add_argument("--no-predict", action="store_true",
                        help="centre the window on the previous estimate instead of moving it on by the last "
                             "velocity")
    window.add_argument("--workers", type=non_negative_int, default=0,
                        help="worker processes that search the whole map for frames read ahead while the "
                             "motion is too erratic for a tracking window: the same answers, ~1.4x the frames/s "
                             "on such a session with 2 cores; each takes 1.5-2 s to start, so it pays on long "
                             "sessions only; not for a live camera (default: 0, all in this process)")


def _add_live_options(t) -> None:
    """The live view's options (Foxglove WebSocket)."""
    from ..bench._live_view import DEFAULT_HOST, DEFAULT_PORT

    live = t.add_argument_group("live view")
    live.add_argument("--live-view", action="store_true",
                      help="serve the run over the Foxglove WebSocket protocol (open ws://HOST:PORT in Foxglove); "
                           "a recorded session is played at the pace of its stamps and its last state served "
                           "until Ctrl-C")
    live.add_argument("--port", type=port, default=DEFAULT_PORT,
                      help=f"live view port; 0 picks a free one (default: {DEFAULT_PORT})")
    live.add_argument("--host", default=DEFAULT_HOST,
                      help=f"live view address; 0.0.0.0 for other machines (default: {DEFAULT_HOST})")
    live.add_argument("--playback-speed", type=non_negative, default=1.0,
                      help="with --live-view, play a recorded session this many times real time; 0 = as fast "
                           "as it tracks (default: 1)")


def register(subparsers) -> None:
    """Add the ``track`` sub-command."""
    t = subparsers.add_parser(
        "track", help="follow a recorded session or a live camera through a map",
        description=_description())
    add_map_option(t, help="map file from `groundmap map build`")
    add_method_option(t, default=None,
                      help="method to locate with (default: the one that built the map; another is refused)")
    t.add_argument("source", metavar="SESSION",
                   help=f"session to follow ({SESSION_HELP}), or camera:DEVICE for a live "
                        "camera (camera:0, camera:/dev/video2); Ctrl-C ends a live run and finishes --out")
    add_out_option(t, help="MCAP file to write the poses to")
    add_tum_option(t, help="also write the reported poses (base_link in frame 'map', metres, z up) as a TUM "
                           "trajectory, `timestamp tx ty tz qx qy qz qw` a line, for evo and SLAM evaluation scripts "
                           "(`groundmap export --tum` writes a session's truth in the same frame)")
    add_force_option(t, help="overwrite --out (and --tum) if it exists")
    t.add_argument("--tracker", choices=(HYPOTHESES, WINDOW), default=HYPOTHESES,
                   help=f"{HYPOTHESES}: odometry and map matches under several hypotheses (default); "
                        f"{WINDOW}: the single-answer tracker of the options below")
    t.add_argument("--odometry-topic", default=None,
                   help=f"pose topic (PoseStamped or Odometry) of the robot's odometry (default: the session's "
                        f"only {ODOMETRY_TYPE} topic, if any)")
    t.add_argument("--no-odometry", action="store_true",
                   help="ignore the session's odometry: move the hypotheses by the frames' own shift")
    _add_window_options(t)
    add_image_topic_option(t)
    add_frame_options(t)
    add_pose_topic_option(t, help="pose topic (the truth for the error) when there are several besides the odometry")
    _add_live_options(t)
    t.add_argument("--camera-api", choices=("auto", "v4l2", "any", "images"), default="auto",
                   help="OpenCV capture back end for camera:DEVICE; 'images' reads a pattern such as "
                        "frames_%%04d.png as if it were a camera (default: auto)")
    add_camera_size_options(t, what="camera ")
    add_json_option(t, help="print the summary as one JSON object")
    add_quiet_option(t)
    t.set_defaults(func=track_command)


def _camera_frames(args):
    from ..datasets._sources import CameraSource, parse_device
    from ..methods.tracking._run import source_frames

    device = args.source[len(CAMERA_PREFIX):]
    if not device:
        raise UserError("SESSION camera: needs a device, e.g. camera:0 or camera:/dev/video2")
    camera = CameraSource(parse_device(device), api=args.camera_api, width=args.width, height=args.height)
    return source_frames(camera), None, camera.description, camera.close, None, args.camera_extrinsics


def _session_frames(args):
    frames, odometry, described, meta = read_track_source(
        args.source, image_topic=args.image_topic, pose_topic=args.pose_topic, odometry_topic=args.odometry_topic,
        use_odometry=not args.no_odometry, camera_extrinsics=args.camera_extrinsics,
        max_pose_gap_ms=args.max_pose_gap_ms)
    return frames, len(frames), described, lambda: None, odometry, meta.get("mount")


def _tracker(args, method, gmap, odometry):
    from ..methods.tracking._bank import HypothesisTracker
    from ..methods.tracking._motion import OdometryMotion, VisualMotion
    from ..methods.tracking._tracker import Tracker

    if args.tracker == WINDOW:
        return Tracker(method, gmap, radius_px=args.radius_px, wide_radius_px=args.wide_radius_px,
                       min_confidence=args.min_confidence, min_score_ratio=args.min_score_ratio,
                       predict=not args.no_predict)
    if args.workers:
        raise UserError(f"--workers {args.workers}: only --tracker window searches ahead in worker processes")
    motion = OdometryMotion(odometry) if odometry else VisualMotion(gmap.mm_per_px)
    return HypothesisTracker(method, gmap, motion=motion)


def _check_outputs(args, camera: bool) -> None:
    """Refuse, before any work, outputs that cannot be written and options a live camera cannot take."""
    inputs = [args.map_file, *([] if camera else [args.source])]
    check_output(args.out, force=args.force, inputs=inputs, example="track.mcap")
    if args.tum is not None:
        if same_file(args.tum, args.out):
            raise UserError(f"--tum {args.tum}: is --out too; give the TUM trajectory a file of its own, "
                            "such as track.tum")
        check_output(args.tum, force=args.force, inputs=inputs, option="--tum", example="track.tum")
        _check_writable(args.tum)
    if camera and args.workers:
        raise UserError(f"--workers {args.workers}: a live camera is tracked frame by frame (reading it ahead "
                        "would delay every answer); leave --workers out")


def _map_and_method(args):
    """The map and the method that built it (``--method`` may only name that one)."""
    from .. import methods
    from ..methods import GroundMap

    gmap = GroundMap.load(args.map_file)
    if args.method is not None and args.method != gmap.method:
        methods.get(args.method)   # an unknown name is reported as such
        raise UserError(f"--method {args.method}: {args.map_file} was built by {gmap.method!r}; track with "
                        f"--method {gmap.method} or build a {args.method} map")
    return gmap, methods.get(gmap.method, **gmap.config)


def _track_meta(args, description: str, odometry: bool) -> dict:
    """What the track file's record says of its run: source, map, tracker and the window tracker's options."""
    meta = {"source": description, "map": str(args.map_file), "tracker": args.tracker, "odometry": odometry}
    if args.tracker == WINDOW:
        meta.update(radius_px=args.radius_px, wide_radius_px=args.wide_radius_px,
                    min_confidence=args.min_confidence, min_score_ratio=args.min_score_ratio,
                    predict=not args.no_predict)
    return meta


def track_command(args) -> int:
    from ..bench._live_view import SUBPROTOCOL, LiveView, paced
    from ..datasets._recorder import written_as_it_comes
    from ..errors import plain_warnings
    from ..methods.tracking._pool import GlobalSearches
    from ..methods.tracking._run import run_track
    from ..methods.tracking._writer import CHANNELS, TrackWriter

    camera = args.source.startswith(CAMERA_PREFIX)
    _check_outputs(args, camera)
    gmap, method = _map_and_method(args)
    frames, total, description, close, odometry, mount = _camera_frames(args) if camera else _session_frames(args)
    tracker = _tracker(args, method, gmap, odometry)
    meta = _track_meta(args, description, odometry is not None)
    workers = args.workers
    try:
        with (LiveView(host=args.host, port=args.port, channels=CHANNELS) if args.live_view
              else contextlib.nullcontext()) as view:
            if not args.json:
                print(f"groundmap: tracking {description} in {args.map_file} ({gmap.method}, {args.tracker} "
                      f"tracker) into {args.out}" + (f", {workers} search workers" if workers else ""),
                      file=sys.stderr)
            if view is not None:
                print(f"groundmap: live view at {view.url} (Foxglove: Open connection, Foxglove WebSocket; "
                      f"subprotocol {SUBPROTOCOL}, older foxglove.websocket.v1 clients are refused)",
                      file=sys.stderr, flush=True)
                if not camera:
                    frames = paced(frames, args.playback_speed)
            with written_as_it_comes(args.out, camera) as target, \
                    TrackWriter(target, gmap, meta=meta, live_view=view, mount=mount, odometry=odometry) as writer, \
                    (GlobalSearches(method, gmap, workers, map_path=args.map_file) if workers
                     else contextlib.nullcontext()) as searches, plain_warnings():
                summary = run_track(frames, tracker, writer=writer, total=total, progress=not args.quiet,
                                    searches=searches)
            if view is not None and not camera and summary.stopped_by == "end":
                view.hold()
    finally:
        close()
    if args.tum is not None:
        _write_tum(args, gmap, summary, writer.mount)
    report = {"source": args.source, "map": str(args.map_file), "method": gmap.method, "tracker": args.tracker,
              "odometry": odometry is not None, "out": str(args.out), "poses_written": writer.poses_written,
              "search_workers": workers, **summary.to_dict()}
    status = 130 if summary.stopped_by == "interrupt" else 0   # Ctrl-C: the file is whole, the run was not
    if args.json:
        print(json.dumps(report, indent=1))
        return status
    print(format_track(report))
    return status


def _check_writable(path: Path) -> None:
    """Refuse, before any tracking, a file that cannot be written (a missing or read-only folder)."""
    existed = path.exists()
    try:
        with open(path, "a"):
            pass
    except OSError as exc:
        raise UserError(f"--tum {path}: cannot be written ({exc.strerror}); choose a file in a folder "
                        "you can write to") from None
    if not existed:
        path.unlink()


def _write_tum(args, gmap, summary, mount) -> None:
    """The reported poses of the run (located frames; base_link in ``map``) as a TUM trajectory."""
    from ..datasets._frames import floor_to_base
    from ..datasets._tum import write_tum
    from ..methods.tracking._writer import floor_pose

    poses = [(stamp, floor_to_base(floor_pose(gmap, step.estimate), mount))
             for stamp, step in zip(summary.stamps, summary.steps) if step.estimate.located]
    write_tum(args.tum, poses, comment=f"groundmap track {args.source} in {args.map_file} ({gmap.method}, "
                                       f"{args.tracker} tracker): reported poses, base_link in frame map (z up)")


def format_track(report: dict) -> str:
    """The summary of a tracking run as a few lines of text."""
    def ms(value):
        return "-" if value is None else f"{value:.2f} ms"

    workers = report.get("search_workers") or 0
    lines = [f"{report['frames']} frames in {report['seconds']:.2f} s: {report['fps']:.1f} frames/s"
             + (f" ({workers} search workers)" if workers else "")
             + (" (stopped by Ctrl-C)" if report.get("stopped_by") == "interrupt" else ""),
             f"located {report['located']}/{report['frames']} (confident {report['confident']}, lost "
             f"{report['lost']}); tracked {report['tracked']}, wide window {report['widened']}, global "
             f"searches {report['global_searches']} (after a rejected window: {report['fallbacks']})",
             f"median locate: tracking {ms(report['track_locate_ms'])} (window ±"
             + ("-" if report["track_radius_px"] is None else f"{report['track_radius_px']:g}")
             + f" px), wide {ms(report['wide_locate_ms'])}, global {ms(report['global_locate_ms'])}"]
    if report["median_error_mm"] is not None:
        lines.append(f"median error {report['median_error_mm']:.2f} mm over {report['poses_with_truth']} frames "
                     "with a pose (floor metres through the map's floor transform)")
    if "out" in report:
        lines.append(f"wrote {report['poses_written']} poses to {report['out']}")
    return "\n".join(lines)
