"""``groundmap track`` and ``groundmap speed``: real-time localization and its measurement."""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

from groundmap.datasets.errors import UserError
from groundmap.datasets.cli_args import SESSION_HELP, count, fraction, names, non_negative, non_negative_int, positive
from groundmap.datasets.outputs import check_output

CAMERA_PREFIX = "camera:"







def register(subparsers) -> None:
    """Add the ``track`` and ``speed`` sub-commands."""
    from .speed import DEFAULT_REPEAT, PRIOR_JITTER_PX, TRACKING_RADIUS_PX
    from groundmap.methods.tracking.tracker import (DEFAULT_MIN_CONFIDENCE, DEFAULT_MIN_SCORE_RATIO, DEFAULT_RADIUS_PX,
                                                    DEFAULT_WIDE_RADIUS_PX)
    from groundmap.methods.tracking.writer import ANNOTATIONS_TOPIC, MAP_TOPIC, POSE_PX_TOPIC, POSE_TOPIC

    t = subparsers.add_parser(
        "track", help="follow a recorded session or a live camera through a map",
        description="Locate frame after frame, each in a window around the previous estimate moved on "
                    "by the last velocity, sized from the motion (twice the recent prediction error, at most "
                    "--radius-px); after a jump out of it, in a wide window (--wide-radius-px, coarse-to-fine); "
                    "then in the whole map. A windowed answer is rejected when it is not located, below "
                    "--min-confidence, scores below --min-score-ratio times the previous answer or lies on "
                    "the window's edge. Writes --out as "
                    f"frames come: {POSE_TOPIC} (geometry_msgs/msg/PoseStamped, frame 'floor', metres), "
                    f"{POSE_PX_TOPIC} (the same in map pixels, frame 'map'), {MAP_TOPIC} (the map's gray "
                    f"mosaic, once) and {ANNOTATIONS_TOPIC} (foxglove_msgs/msg/ImageAnnotations: footprint "
                    f"and trail to lay over {MAP_TOPIC} in Foxglove's Image panel), all stamped like the "
                    "input frames. Prints frames/s, global searches and, when the frames have poses, the "
                    "median error.")
    t.add_argument("--map", required=True, type=Path, dest="map_file", help="map file from `groundmap map build`")
    t.add_argument("--method", default=None,
                   help="method to locate with (default: the one that built the map; another is refused)")
    t.add_argument("source", metavar="SESSION",
                   help=f"session to follow ({SESSION_HELP}), or camera:DEVICE for a live "
                        "camera (camera:0, camera:/dev/video2); Ctrl-C ends a live run and finishes --out")
    t.add_argument("--out", required=True, type=Path, help="MCAP file to write the poses to")
    t.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    t.add_argument("--radius-px", type=positive, default=DEFAULT_RADIUS_PX,
                   help="largest half-size of the tracking window in map pixels; the window is sized from the "
                        f"motion below that (default: {DEFAULT_RADIUS_PX:g})")
    t.add_argument("--wide-radius-px", type=non_negative, default=DEFAULT_WIDE_RADIUS_PX,
                   help="half-size of the wide window searched after a jump out of the tracking window, "
                        f"before the whole map; 0 = none (default: {DEFAULT_WIDE_RADIUS_PX:g})")
    t.add_argument("--min-confidence", type=fraction, default=DEFAULT_MIN_CONFIDENCE,
                   help="a windowed answer less confident than this falls back to a whole-map search "
                        f"(default: {DEFAULT_MIN_CONFIDENCE:g}, suited to the default method; the gray "
                        "methods' confidences are lower, try 0.02)")
    t.add_argument("--min-score-ratio", type=fraction, default=DEFAULT_MIN_SCORE_RATIO,
                   help="a windowed answer scoring below this share of the previous answer's score falls "
                        f"back to a whole-map search (default: {DEFAULT_MIN_SCORE_RATIO:g})")
    t.add_argument("--no-predict", action="store_true",
                   help="centre the window on the previous estimate instead of moving it on by the last "
                        "velocity")
    t.add_argument("--image-topic", default=None, help="image topic when the session has several")
    t.add_argument("--pose-topic", default=None, help="pose topic (the truth for the error) when there are several")
    t.add_argument("--camera-api", choices=("auto", "v4l2", "any", "images"), default="auto",
                   help="OpenCV capture back end for camera:DEVICE; 'images' reads a pattern such as "
                        "frames_%%04d.png as if it were a camera (default: auto)")
    t.add_argument("--width", type=count, default=320, help="camera width to ask for (default: 320)")
    t.add_argument("--height", type=count, default=240, help="camera height to ask for (default: 240)")
    t.add_argument("--workers", type=non_negative_int, default=0,
                   help="worker processes that search the whole map for frames read ahead while the motion "
                        "is too erratic for a tracking window: the same answers, ~1.4x the frames/s on such "
                        "a session with 2 cores; each takes 1.5-2 s to start and holds a copy of the map, so "
                        "it pays on long sessions only; not for a live camera, which cannot be read ahead "
                        "(default: 0, all in this process)")
    t.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=track_command)

    s = subparsers.add_parser(
        "speed", help="time map building, global and tracking locates against cv2.matchTemplate",
        description="For each method and crop: median ms per whole-map locate and per tracking locate "
                    f"(window of ±{TRACKING_RADIUS_PX:g} px, the tracker's for a prediction {PRIOR_JITTER_PX} px "
                    "off, around the true place moved by up to that), map build seconds, and in the same "
                    "run, on the same map and crops, cv2.matchTemplate(TM_CCORR_NORMED) of the gray crop on "
                    "the gray map as the baseline, with the ratio method/baseline and how often each answer "
                    "is correct (and, for the first method, the same as its exhaustive search); then the "
                    "frames/s of `groundmap track` with the first method over the queries replayed as a "
                    "serpentine path; peak memory (ru_maxrss, worker processes included); the machine "
                    "(CPU model, cores, load); and "
                    "issue 6's targets read against it. See docs/performance.md.")
    s.add_argument("--survey", type=Path, default=None, metavar="SESSION",
                   help=f"survey session, {SESSION_HELP} (default: the bench's data/default/, recorded when missing)")
    s.add_argument("--queries", type=Path, default=None, metavar="SESSION",
                   help="query session with true poses (default: queries.mcap beside --survey)")
    s.add_argument("--methods", type=names, default=None,
                   help="comma-separated methods (default: the default method, then all others)")
    s.add_argument("--crops", type=names, default=None,
                   help="comma-separated HxW crops (default: the bench matrix's, 200x300,120x160,60x120)")
    s.add_argument("--repeat", type=count, default=DEFAULT_REPEAT,
                   help=f"query crops timed per method and crop; medians are reported (default: {DEFAULT_REPEAT})")
    s.add_argument("--no-track", action="store_true", help="skip the tracking-throughput run")
    s.add_argument("--json", action="store_true", help="print the report as one JSON object")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=speed_command)


# ---------------------------------------------------------------- track

def _frames_of(args):
    """``(frames, total, description, closer)`` of the SESSION argument (a session or camera:DEVICE)."""
    if args.source.startswith(CAMERA_PREFIX):
        from groundmap.datasets.sources import CameraSource, parse_device

        from groundmap.methods.tracking.run import source_frames

        device = args.source[len(CAMERA_PREFIX):]
        if not device:
            raise UserError("SESSION camera: needs a device, e.g. camera:0 or camera:/dev/video2")
        camera = CameraSource(parse_device(device), api=args.camera_api, width=args.width, height=args.height)
        return source_frames(camera), None, camera.description, camera.close
    from groundmap.datasets.cli import plain_warnings
    from groundmap.datasets.mcap_io import read_session

    with plain_warnings():
        session = read_session(args.source, image_topic=args.image_topic, pose_topic=args.pose_topic,
                               require_poses=False)
    return session.frames, len(session), f"session {args.source} ({len(session)} frames)", lambda: None


def track_command(args) -> int:
    from groundmap import methods
    from groundmap.methods import GroundMap

    from groundmap.methods.tracking.pool import GlobalSearches
    from groundmap.methods.tracking.run import run_track
    from groundmap.methods.tracking.tracker import Tracker
    from groundmap.methods.tracking.writer import TrackWriter

    session = [] if args.source.startswith(CAMERA_PREFIX) else [args.source]
    check_output(args.out, force=args.force, inputs=[args.map_file, *session], example="track.mcap")
    gmap = GroundMap.load(args.map_file)
    if args.method is not None and args.method != gmap.method:
        methods.get(args.method)   # an unknown name is reported as such
        raise UserError(f"--method {args.method}: {args.map_file} was built by {gmap.method!r}; track with "
                        f"--method {gmap.method} or build a {args.method} map")
    method = methods.get(gmap.method, **gmap.config)
    tracker = Tracker(method, gmap, radius_px=args.radius_px, wide_radius_px=args.wide_radius_px,
                      min_confidence=args.min_confidence, min_score_ratio=args.min_score_ratio,
                      predict=not args.no_predict)
    workers = args.workers
    if args.source.startswith(CAMERA_PREFIX) and workers:
        raise UserError(f"--workers {workers}: a live camera is tracked frame by frame (reading it ahead "
                        "would delay every answer); leave --workers out")
    frames, total, description, close = _frames_of(args)
    meta = {"source": description, "map": str(args.map_file), "radius_px": args.radius_px,
            "wide_radius_px": args.wide_radius_px, "min_confidence": args.min_confidence, "min_score_ratio": args.min_score_ratio,
            "predict": not args.no_predict}
    try:
        if not args.json:
            print(f"groundmap: tracking {description} in {args.map_file} ({gmap.method}) into {args.out}"
                  + (f", {workers} search workers" if workers else ""), file=sys.stderr)
        with TrackWriter(args.out, gmap, meta=meta) as writer, \
                (GlobalSearches(method, gmap, workers, map_path=args.map_file) if workers
                 else contextlib.nullcontext()) as searches:
            summary = run_track(frames, tracker, writer=writer, total=total, progress=not args.quiet,
                                searches=searches)
    finally:
        close()
    report = {"source": args.source, "map": str(args.map_file), "method": gmap.method, "out": str(args.out),
              "poses_written": writer.poses_written, "search_workers": workers, **summary.to_dict()}
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    print(format_track(report))
    return 0


def format_track(report: dict) -> str:
    """The summary of a tracking run as a few lines of text."""
    def ms(value):
        return "-" if value is None else f"{value:.2f} ms"

    workers = report.get("search_workers") or 0
    lines = [f"{report['frames']} frames in {report['seconds']:.2f} s: {report['fps']:.1f} frames/s"
             + (f" ({workers} search workers)" if workers else "")
             + (" (stopped by Ctrl-C)" if report.get("stopped_by") == "interrupt" else ""),
             f"located {report['located']}/{report['frames']}; tracked {report['tracked']}, wide window "
             f"{report['widened']}, global searches {report['global_searches']} (after a rejected window: "
             f"{report['fallbacks']})",
             f"median locate: tracking {ms(report['track_locate_ms'])} (window ±"
             + ("-" if report["track_radius_px"] is None else f"{report['track_radius_px']:g}")
             + f" px), wide {ms(report['wide_locate_ms'])}, global {ms(report['global_locate_ms'])}"]
    if report["median_error_mm"] is not None:
        lines.append(f"median error {report['median_error_mm']:.2f} mm over {report['poses_with_truth']} frames "
                     "with a pose (floor metres through the map's floor transform)")
    if "out" in report:
        lines.append(f"wrote {report['poses_written']} poses to {report['out']}")
    return "\n".join(lines)


# ---------------------------------------------------------------- speed

def speed_command(args) -> int:
    from .matrix import load_matrix
    from .speed import default_dataset_paths, default_methods, measure_speed

    if args.queries is not None and args.survey is None:
        raise UserError("--queries needs --survey (the map is built from the survey)")
    if args.survey is None:
        survey, queries = default_dataset_paths(progress=not args.quiet)
    else:
        survey = args.survey
        queries = args.queries or survey.parent / "queries.mcap"
        if not Path(queries).exists():
            raise UserError(f"{queries}: no query session; give --queries (a session with true poses)")
    matrix = load_matrix()
    report = measure_speed(survey, queries, method_names=args.methods or default_methods(),
                           crops=args.crops or list(matrix.crops), repeat=args.repeat,
                           tolerance_mm=matrix.tolerance_mm, track=not args.no_track, progress=not args.quiet)
    print(json.dumps(report, indent=1) if args.json else format_speed(report))
    return 0


def format_speed(report: dict) -> str:
    """The speed report as a markdown table and a few lines, the targets last."""
    from .speed import MEMORY_SAMPLE_S

    head = ("| method | crop | map build s | global ms | first global ms | tracking ms | cv2 ms | "
            "global / cv2 | correct: global | tracking | cv2 | = exhaustive |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in report["results"]:
        agreement = "-" if r["exhaustive_agreement"] is None else f"{r['exhaustive_agreement']:.2f}"
        lines.append(f"| {r['method']} | {r['crop']} | {r['map_build_s']:.2f} | {r['global_ms']:.2f} | "
                     f"{r['first_global_ms']:.1f} | {r['tracking_ms']:.2f} | {r['baseline_ms']:.2f} | "
                     f"{r['ratio']:.3f} | {r['global_correct']:.2f} | {r['tracking_correct']:.2f} | "
                     f"{r['baseline_correct']:.2f} | {agreement} |")
    m = report["machine"]
    lines += ["", f"{report['repeat']} query crops per row (medians); tracking window ±{report['tracking_radius_px']:g} px; "
                  f"correct = within {report['tolerance_mm']:g} mm of the map-relative truth; "
                  "= exhaustive: share of global answers where the exhaustive search puts them",
              f"machine: {m['cpu_model']}, {m['cpus']} CPUs ({m['usable_cpus']} usable), load average "
              f"{m['load_average']:g} at the start and {report['load_average_end']:g} at the end; "
              f"{m['platform']}, Python {m['python']}, NumPy {m['numpy']}, SciPy {m['scipy']}, OpenCV {m['opencv']}"]
    if report["track"]:
        tr = report["track"]
        lines += ["", f"track ({tr['method']}, queries replayed as a serpentine path, tracking window up to "
                      f"±{tr['radius_px']:g} px, wide window ±{tr['wide_radius_px']:g} px):", format_track(tr)]
        if tr.get("one_process") is not None:
            lines.append(f"in one process: {tr['one_process']['fps']:.1f} frames/s; the search workers "
                         f"started in {tr['workers_start_s']:.1f} s (before the timed run)")
    builds = [f"{r['method']} {r['map_build_s']:.1f} s, of which {r['calibrate_s']:.1f} s located thresholds"
              for r in {r["method"]: r for r in report["results"]}.values() if r.get("calibrate_s") is not None]
    if builds:
        lines += ["", "map builds with located thresholds: " + "; ".join(builds)]
    lines += ["", f"peak memory: {report['peak_rss_mb']:.0f} MB in this process (ru_maxrss), "
                  f"{report['peak_total_mb']:.0f} MB with its worker processes (resident memory summed every "
                  f"{MEMORY_SAMPLE_S * 1000:g} ms); total {report['seconds']:.0f} s"]
    if report["targets"]:
        lines += ["", "targets (issue 6):"]
        lines += [f"- {t['target']}: {t['measured']} (target {t['limit']}): {'met' if t['met'] else 'NOT met'}"
                  for t in report["targets"]]
    return "\n".join(lines)
