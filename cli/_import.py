"""``groundmap import hdground|microgps|tum SOURCE --out FILE.mcap``: public datasets as sessions."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from ..datasets._outputs import check_output
from ..datasets.importers._pose_lists import MICROGPS_CALIBRATION, microgps_scale, pose_from_transform, read_pose_list
from ..datasets.importers._session_file import write_imported
from ..datasets.importers._tum_images import DEFAULT_TRAJECTORY, read_timed_images
from ..errors import UserError
from ._grid_options import add_grid_option, check_grid_count, path_meta
from ._options import (
    add_camera_extrinsics_option,
    add_force_option,
    add_image_format_options,
    add_mm_per_px_option,
    add_out_option,
    add_quiet_option,
    add_role_option,
    positive,
)


def register(subparsers) -> None:
    """Add ``import`` with one sub-command per dataset format."""
    parser = subparsers.add_parser(
        "import", help="turn a public ground-texture dataset into a session file",
        description="Write a public dataset's images and poses as an MCAP session like a recorded one "
                    "(ROS 2 messages, poses in floor metres, the scale in the metadata).",
        epilog="example:\n  groundmap import hdground office_carpet/database.txt --mm-per-px 0.2 --out office.mcap")
    formats = parser.add_subparsers(dest="format_name", metavar="FORMAT", required=True)
    hd = formats.add_parser("hdground", help="HD Ground: a pose file of image paths and 'a b c d e f 0 0 1'",
                            description="HD Ground (github.com/JanFabianSchmid/HD_Ground): SOURCE is a pose "
                                        "file (database.txt, a test sequence's .txt); poses marked '* ' are "
                                        "unverified and skipped.")
    hd.add_argument("source", type=Path, metavar="SOURCE", help="the pose file")
    _common(hd, scale_help="mm per pixel of the camera (required: the pose files do not say)")
    hd.set_defaults(func=_hdground)
    mgps = formats.add_parser("microgps", help="Micro-GPS: database.txt of image paths and 3×3 poses",
                              description="Micro-GPS (github.com/zhangaigh/micro-gps-cpp): SOURCE is the "
                                          "dataset folder holding database.txt, or a pose file in it.")
    mgps.add_argument("source", type=Path, metavar="SOURCE", help="dataset folder or its database.txt")
    mgps.add_argument("--calibration", type=Path, default=None,
                      help="calibration file with mm_per_pixel (default: robot_camera_calibration.txt beside "
                           "database.txt)")
    _common(mgps, scale_help="mm per pixel (default: from the calibration file)")
    mgps.set_defaults(func=_microgps)
    tum = formats.add_parser("tum", help="PathTex/GroundSLAM: image_names.txt, times.txt, a TUM trajectory",
                             description="A data root as GroundSLAM reads it (github.com/sair-lab/GroundSLAM): "
                                         "image_names.txt, times.txt, rgb/ (or images/, image_0/), and a TUM "
                                         "trajectory (timestamp tx ty tz qx qy qz qw) of the camera, or with "
                                         "--body-frame of a robot body in a z-up world.")
    tum.add_argument("source", type=Path, metavar="SOURCE", help="the data root")
    tum.add_argument("--trajectory", type=Path, default=None,
                     help=f"TUM trajectory file (default: SOURCE/{DEFAULT_TRAJECTORY})")
    tum.add_argument("--max-dt-ms", type=positive, default=20.0,
                     help="an image takes the trajectory pose nearest in time within this (default 20)")
    tum.add_argument("--body-frame", action="store_true",
                     help="the trajectory is a robot body's (base_link, REP 103: z up) in a z-up world, not the "
                          "camera's; the camera follows by --camera-extrinsics")
    add_camera_extrinsics_option(tum, help="with --body-frame: base_link -> the camera's optical frame (default: "
                                           "straight over it, image top forward)")
    _common(tum, scale_help="mm per pixel of the camera (required: the files do not say)")
    tum.set_defaults(func=_tum)


def _common(parser: argparse.ArgumentParser, *, scale_help: str) -> None:
    add_out_option(parser, help="MCAP file to write")
    add_force_option(parser)
    add_mm_per_px_option(parser, help=scale_help)
    add_role_option(parser, default=None,
                    help="what the session is for (default: survey, queries for a list without poses)")
    add_grid_option(parser)
    add_image_format_options(parser, default="png",
                             help="image compression in the file (default: png, the dataset's pixels kept exactly)")
    add_quiet_option(parser)


def _check_out(args, *inputs: Path, images: list[Path]) -> None:
    """Refuse a listed image that is missing, an existing --out without --force, and every file the
    import reads (its images too) even with it: all before the first frame is written."""
    missing = [path for path in images if not path.is_file()]
    if missing:
        raise UserError(f"{missing[0]}: no such image ({len(missing)} of the {len(images)} listed are missing); "
                        "image paths are relative to the list's folder")
    check_output(args.out, force=args.force, inputs=[args.source, *inputs, *images])


def _write(args, entries, count: int, meta: dict, mm_per_px: float) -> int:
    with tqdm(total=count, unit="frame", desc="import", file=sys.stderr, leave=False,
              disable=args.quiet) as bar:
        written = write_imported(entries, args.out, mm_per_px=mm_per_px, role=args.role, meta=meta,
                                 image_format=args.image_format, jpeg_quality=args.jpeg_quality,
                                 progress=bar.update)
    return written


def _role(args, posed: bool, where: Path) -> str:
    """``--role`` or, when not given, survey for a list with poses and queries for a pose-less one."""
    if args.role is None:
        return "survey" if posed else "queries"
    if args.role == "survey" and not posed:
        raise UserError(f"{where}: lists images without poses (a query list); a survey needs poses, "
                        "so import it with --role queries or leave --role out")
    return args.role


def _pose_list_import(args, *, dataset: str, pose_file: Path, mm_per_px: float | None, unverified_ok: bool,
                      extra_inputs: tuple = ()) -> int:
    if pose_file.is_dir():
        lists = sorted(p.name for p in pose_file.glob("*.txt"))
        raise UserError(f"{pose_file}: is a folder; give the pose file inside it"
                        + (f" ({', '.join(lists[:4])})" if lists else " (database.txt or a test sequence's .txt)"))
    if mm_per_px is None:
        raise UserError(f"{pose_file}: the scale is unknown; pass --mm-per-px")
    _check_out(args, pose_file, *extra_inputs, images=[])
    poses = read_pose_list(pose_file, allow_unverified_marker=unverified_ok)
    _check_out(args, pose_file, *extra_inputs, images=poses.images)
    args.role = _role(args, poses.posed, pose_file)
    check_grid_count(args.grid, len(poses.images), str(pose_file))

    def pose_of(transform):
        if transform is None:
            return lambda im: None
        return lambda im: pose_from_transform(transform, im.shape[1], im.shape[0], mm_per_px,
                                              centre_at_half=dataset == "microgps")

    entries = ((image, None, pose_of(t)) for image, t in zip(poses.images, poses.transforms))
    meta = {"source": {"dataset": dataset, "file": str(pose_file), "unverified_skipped": poses.unverified}}
    meta.update(path_meta(args.grid))
    written = _write(args, entries, len(poses.images), meta, mm_per_px)
    skipped = f"; skipped {poses.unverified} unverified pose(s)" if poses.unverified else ""
    kind = "" if poses.posed else " (a query list without poses)"
    print(f"groundmap: wrote {written} frames{kind} to {args.out}{skipped}", file=sys.stderr)
    return 0


def _hdground(args) -> int:
    return _pose_list_import(args, dataset="hdground", pose_file=args.source, mm_per_px=args.mm_per_px,
                             unverified_ok=True)


def _microgps(args) -> int:
    pose_file = args.source / "database.txt" if args.source.is_dir() else args.source
    if args.calibration is not None and not args.calibration.is_file():
        raise UserError(f"--calibration {args.calibration}: no such calibration file"
                        + ("; leave it out, --mm-per-px gives the scale" if args.mm_per_px else ""))
    calibrated = microgps_scale(pose_file.parent, args.calibration)
    scale = args.mm_per_px or calibrated
    read = args.calibration or pose_file.parent / MICROGPS_CALIBRATION   # the one read by itself is an input too
    calibration = [read] if read.is_file() else []
    return _pose_list_import(args, dataset="microgps", pose_file=pose_file, mm_per_px=scale, unverified_ok=False,
                             extra_inputs=tuple(calibration))


def _tum(args) -> int:
    if args.mm_per_px is None:
        raise UserError(f"{args.source}: the scale is unknown; pass --mm-per-px")
    _check_out(args, *([args.trajectory] if args.trajectory else []), images=[])
    if args.camera_extrinsics is not None and not args.body_frame:
        raise UserError("--camera-extrinsics: only with --body-frame (a camera trajectory needs no mount)")
    timed = read_timed_images(args.source, trajectory=args.trajectory, max_dt_ms=args.max_dt_ms,
                              body_frame=args.body_frame, mount=args.camera_extrinsics)
    _check_out(args, *timed.files, *timed.images,
               images=[timed.images[k] for k, p in enumerate(timed.poses) if p is not None])
    args.role = _role(args, True, args.source)
    keep = [k for k, pose in enumerate(timed.poses) if pose is not None]
    if not keep:
        raise UserError(f"{args.source}: no image time lies within {args.max_dt_ms:g} ms of a trajectory pose; "
                        "check the trajectory or --max-dt-ms")
    check_grid_count(args.grid, len(keep), f"{args.source} (images with a pose)")
    entries = ((timed.images[k], timed.stamps_ns[k], lambda im, p=timed.poses[k]: p) for k in keep)
    meta = {"source": {"dataset": "tum", "root": str(args.source),
                       "trajectory": str(args.trajectory or args.source / DEFAULT_TRAJECTORY),
                       "without_pose_skipped": len(timed.images) - len(keep),
                       "y_mirrored": timed.mirrored, "body_frame": bool(args.body_frame)}}
    meta.update(path_meta(args.grid))
    written = _write(args, entries, len(keep), meta, args.mm_per_px)
    skipped = len(timed.images) - len(keep)
    note = f"; skipped {skipped} image(s) without a trajectory pose within {args.max_dt_ms:g} ms" if skipped else ""
    if args.body_frame:
        note += "; the trajectory read as a robot body's in a z-up world (--body-frame), the camera on its mount"
    elif timed.mirrored:
        note += ("; the trajectory's camera looks down a z-up world (rolled 180°, optical frame), "
                 "so floor y is its -y and yaw its -yaw")
    else:
        note += ("; the trajectory read as camera poses with z into the floor (a robot body's poses in a z-up "
                 "world need --body-frame)")
    print(f"groundmap: wrote {written} frames to {args.out}{note}", file=sys.stderr)
    return 0
