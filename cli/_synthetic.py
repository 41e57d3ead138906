"""``groundmap record synthetic``: the simulated robot's options and handler.

:mod:`._record` adds the sub-command and calls :func:`add_arguments` and
:func:`run`.
"""

from __future__ import annotations

import argparse
import sys
import time

from tqdm import tqdm

from ..datasets._atomic import output_set
from ..datasets._memory import check_memory
from ..datasets._outputs import check_output_folder
from ..datasets._plan import SurveyPlan
from ..datasets.synthetic._camera import Camera
from ..datasets.synthetic._dataset import FLOORS, dataset_plan, planned_frames, record_dataset
from ..datasets.synthetic._geometry import floor_extent, survey_footprint
from ..datasets.synthetic._textured import TEXTURES, texture_size_mm
from ..datasets.synthetic._tracking_drive import shortest_duration_s
from ..errors import UserError
from ._options import (
    add_force_option,
    add_grid_size_options,
    add_image_format_options,
    add_out_option,
    add_quiet_option,
    count,
    fraction,
    non_negative,
    non_negative_int,
    positive,
)

#: Floor render resolution (mm per pixel) and its peak bytes per pixel while rendering (measured on the
#: default parquet floor: image, plank labels and coordinates, wear field).
FLOOR_MM_PER_PX = 0.625
FLOOR_BYTES_PER_PX = 48
#: A tracking drive's camera rate.
TRACKING_HZ = 30
from ..datasets.synthetic._drive_sessions import DRIVE_QUERIES, PATHS, record_drive


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``record synthetic`` to ``parser``."""
    add_out_option(parser, metavar="DIR", help="folder for survey.mcap, queries.mcap, offmap.mcap (hard.mcap with "
                                               "--hard) and floor.png")
    parser.add_argument("--floor", choices=FLOORS, default="parquet",
                        help="a procedural floor (herringbone oak parquet, the default; low-contrast, repeating "
                             "laminate; terrazzo; a plank deck, alike under a half turn; coarse stone with partial "
                             "repeats) or a photographed texture (datasets/textures/SOURCES.md), whose survey "
                             "plan is fitted to its size")
    parser.add_argument("--floor-size-m", type=positive, default=None, metavar="M",
                        help="render a procedural floor M x M metres and fit the survey plan to it "
                             "(default: the thesis's 9 x 17 stops on a floor around them)")
    parser.add_argument("--queries", type=non_negative_int, default=None, metavar="N",
                        help="on-map queries per set, within:between columns as the thesis's 153:36 "
                             "(default: one per survey stop, and 36 between)")
    parser.add_argument("--hard", action="store_true",
                        help="also write hard.mcap: the queries' places under the hard set's nuisances "
                             "(docs/synthetic-data.md)")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seeds the floor and every session (default 0)")
    parser.add_argument("--query-rotation-deg", type=non_negative, default=1.0, metavar="DEG",
                        help="standard deviation of the queries' yaw in degrees (default 1)")
    parser.add_argument("--query-scale-pct", type=non_negative, default=1.0, metavar="PCT",
                        help="standard deviation of the queries' scale change in percent, as from "
                             "camera tilt (default 1)")
    parser.add_argument("--offmap", type=non_negative_int, default=100, metavar="N",
                        help="number of off-map queries, on floor the survey did not see (default 100; "
                             "0 writes no offmap.mcap)")
    add_image_format_options(parser, default="jpeg", help="image encoding in the MCAP files (default jpeg)",
                             jpeg_default=90, jpeg_metavar="Q",
                             jpeg_help="JPEG quality 1-100 (default 90, about a webcam's MJPEG stream)")
    add_grid_size_options(parser, columns_help="survey columns (default 9, the thesis's); a free path covers this "
                                               "grid's footprint",
                          stops_help="stops per column (default 17, the thesis's)")
    parser.add_argument("--sittings", type=count, default=3,
                        help="the survey is taken in this many sittings, each with its own light (default 3)")
    drive = parser.add_argument_group(
        "free paths (--path serpentine|random-walk): a robot driving at --speed with wheel odometry on /odom")
    drive.add_argument("--path", choices=("grid",) + PATHS, default="grid",
                       help="the survey: the thesis's grid of stops (default), lanes to and fro at heading "
                            "0/180 degrees, or a random walk that loops over itself")
    drive.add_argument("--overlap", type=fraction, default=0.5,
                       help="share of a view's width successive frames share along the path (default 0.5)")
    drive.add_argument("--lane-spacing-mm", type=positive, default=200.0, metavar="MM",
                       help="largest distance between serpentine lanes (default 200; the view is 300 mm tall)")
    drive.add_argument("--length-m", type=positive, default=30.0, metavar="M",
                       help="how far the random walk drives (default 30)")
    drive.add_argument("--speed", type=positive, default=0.3, metavar="M/S", help="forward speed (default 0.3)")
    drive.add_argument("--odometry-scale-pct", type=non_negative, default=1.0, metavar="PCT",
                       help="odometry's distance error in percent, sign drawn per drive (default 1)")
    drive.add_argument("--heading-walk-deg", type=non_negative, default=0.2, metavar="DEG",
                       help="odometry heading random walk in degrees per square root of metre (default 0.2)")
    drive.add_argument("--tracking-seconds", type=non_negative, default=0.0, metavar="S",
                       help="also write tracking.mcap: a 30 Hz camera wandering for S seconds with a stop, a "
                            "turn on the spot and one kidnap (default 0: none; 130 is the usual)")
    add_force_option(parser, help="overwrite the files of an earlier run in --out")
    add_quiet_option(parser)


#: Every file a synthetic set may hold: a new recording into the folder replaces the whole set.
SET_FILES = ("survey.mcap", "queries.mcap", "offmap.mcap", "hard.mcap", "tracking.mcap", "floor.png")


def output_names(args: argparse.Namespace) -> list[str]:
    """The files ``record synthetic`` writes into ``--out`` with these options."""
    return (["survey.mcap", "queries.mcap"] + (["offmap.mcap"] if args.offmap else [])
            + (["hard.mcap"] if args.hard else []) + (["tracking.mcap"] if args.tracking_seconds else [])
            + ["floor.png"])


#: The largest standard deviation of the queries' scale (percent) a recording takes.
MAX_QUERY_SCALE_PCT = 10


def _check_combination(args: argparse.Namespace) -> None:
    """Options that belong to the other kind of survey are refused, not ignored."""
    if args.path == "grid" and args.tracking_seconds:
        raise UserError("--tracking-seconds: the tracking drive is recorded with a free-path survey; "
                        "add --path serpentine (or random-walk), or leave --tracking-seconds out")
    if 0 < args.tracking_seconds < shortest_duration_s():
        raise UserError(f"--tracking-seconds {args.tracking_seconds:g}: too short for the drive's stop and kidnap; "
                        f"give at least {shortest_duration_s():g}")
    if args.path != "grid" and args.hard:
        raise UserError(f"--hard: the hard query set is made for the grid survey, not --path {args.path}; "
                        "leave --hard out or use the grid")
    if args.query_scale_pct > MAX_QUERY_SCALE_PCT:
        raise UserError(f"--query-scale-pct {args.query_scale_pct:g}: at most {MAX_QUERY_SCALE_PCT} (the scale is "
                        f"drawn up to 3 standard deviations, so {MAX_QUERY_SCALE_PCT} % already scales a query by "
                        "0.7 to 1.3, far more than a tilted camera's few percent)")
    if args.overlap >= 0.95:
        raise UserError(f"--overlap {args.overlap:g}: successive frames would barely move; give less than 0.95")


def _memory_needed(args: argparse.Namespace, plan: SurveyPlan, floor_size_mm: float | None) -> float:
    """Bytes the recording holds at its peak: the rendered floor and every frame it renders."""
    camera = Camera()
    if args.floor in TEXTURES:
        width_mm, height_mm = texture_size_mm(args.floor)
    elif floor_size_mm:
        width_mm = height_mm = floor_size_mm
    else:
        _, width_mm, height_mm = floor_extent(plan, camera)
    floor_bytes = width_mm * height_mm / FLOOR_MM_PER_PX ** 2 * FLOOR_BYTES_PER_PX
    frames = planned_frames(plan, offmap=args.offmap, queries=args.queries, hard=args.hard)
    if args.path != "grid":
        step_mm = (1.0 - args.overlap) * camera.footprint_mm[0]
        x0, y0, x1, y1 = survey_footprint(plan, camera)
        lanes = (y1 - y0) * 1000.0 / args.lane_spacing_mm + 1
        frames += lanes * ((x1 - x0) * 1000.0 / step_mm + 1) + args.length_m * 1000.0 / step_mm
        frames += args.tracking_seconds * TRACKING_HZ
    return floor_bytes + frames * camera.width * camera.height * 3 * 2


def _checked_plan(args: argparse.Namespace, given: SurveyPlan | None, floor_size_mm: float | None) -> SurveyPlan:
    """The survey plan, after every option's combination and the memory it implies were checked."""
    _check_combination(args)
    if floor_size_mm:
        side_px = floor_size_mm / FLOOR_MM_PER_PX
        check_memory(side_px * side_px * FLOOR_BYTES_PER_PX,
                     f"--floor-size-m {args.floor_size_m:g}: rendering the floor", "use a smaller --floor-size-m")
    plan = dataset_plan(args.floor, floor_size_mm=floor_size_mm, plan=given)
    check_memory(_memory_needed(args, plan, floor_size_mm),
                 f"the {args.floor} floor with a {plan.columns}x{plan.stops} survey",
                 "use a smaller --floor-size-m, fewer --columns/--stops/--queries/--offmap"
                 + (" or a shorter drive" if args.path != "grid" else ""))
    return plan


def _remove_stale(args: argparse.Namespace) -> None:
    """Remove the files of an earlier set (``--force``) this recording did not write, so that no off-map,
    hard or tracking file of another floor or plan stays beside the new survey; one line names them."""
    stale = [args.out / name for name in SET_FILES if name not in output_names(args) and (args.out / name).exists()]
    for path in stale:
        path.unlink()
    if stale:
        print(f"groundmap: removed the earlier recording's {', '.join(p.name for p in stale)} from {args.out} "
              "(not part of this set)", file=sys.stderr)


def _say(args: argparse.Namespace, line: str) -> None:
    """A progress line on stderr, which ``--quiet`` silences with the bar."""
    if not args.quiet:
        print(line, file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    """Record the synthetic dataset; print what was written. Returns the exit status."""
    given = None
    if args.columns is not None or args.stops is not None:
        defaults = SurveyPlan()
        given = SurveyPlan(columns=args.columns or defaults.columns, stops=args.stops or defaults.stops)
    floor_size_mm = args.floor_size_m * 1000.0 if args.floor_size_m else None
    plan = _checked_plan(args, given, floor_size_mm)
    check_output_folder(args.out, SET_FILES, force=args.force)
    if args.path != "grid":
        return _run_drive(args, given, floor_size_mm)
    total = planned_frames(plan, offmap=args.offmap, queries=args.queries, hard=args.hard)
    started = time.perf_counter()
    _say(args, f"rendering the {args.floor} floor (seed {args.seed}) and {total} frames")
    with output_set(), tqdm(total=total, unit="frame", desc="synthetic", file=sys.stderr, leave=False,
                            disable=args.quiet) as bar:
        written = record_dataset(args.out, floor=args.floor, seed=args.seed,
                                 query_rotation_deg=args.query_rotation_deg,
                                 query_scale_pct=args.query_scale_pct, offmap=args.offmap,
                                 image_format=args.image_format, jpeg_quality=args.jpeg_quality, plan=given,
                                 sittings=args.sittings, progress=bar.update, floor_size_mm=floor_size_mm,
                                 queries=args.queries, hard=args.hard)
    _remove_stale(args)
    for name, path in written.items():
        print(f"{name:8s} {path}  ({path.stat().st_size / 1e6:.1f} MB)")
    _say(args, f"recorded in {time.perf_counter() - started:.1f} s")
    return 0


def _run_drive(args: argparse.Namespace, given: SurveyPlan | None, floor_size_mm: float | None) -> int:
    """Record a free-path survey (and, when asked, a tracking drive) with its queries."""
    started = time.perf_counter()
    _say(args, f"rendering the {args.floor} floor (seed {args.seed}) and a {args.path} drive")
    with output_set():   # the survey, its queries and the off-map set, or none of them
        written, drive = record_drive(
            args.out, path=args.path, floor=args.floor, seed=args.seed, plan=given, floor_size_mm=floor_size_mm,
            overlap=args.overlap, lane_spacing_mm=args.lane_spacing_mm, length_m=args.length_m, speed_m_s=args.speed,
            odometry_scale_pct=args.odometry_scale_pct, heading_walk_deg=args.heading_walk_deg,
            queries=DRIVE_QUERIES if args.queries is None else args.queries, offmap=args.offmap,
            scale_pct=args.query_scale_pct, tracking_seconds=args.tracking_seconds, image_format=args.image_format,
            jpeg_quality=args.jpeg_quality, progress=not args.quiet)
    _remove_stale(args)
    for name, path in written.items():
        print(f"{name:8s} {path}  ({path.stat().st_size / 1e6:.1f} MB)")
    _say(args, f"{len(drive.frames)} survey frames, odometry drift up to {drive.meta['odometry_drift_mm']:.0f} mm; "
               f"recorded in {time.perf_counter() - started:.1f} s")
    return 0
