"""``groundmap export SESSION --out DIR``: a session's frames as image files and a poses CSV (or a TUM file)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..datasets._export import POSES_CSV, export_frames, export_tum, record_back_command
from ..errors import UserError
from ._options import (
    SESSION_HELP,
    add_force_option,
    add_frame_options,
    add_image_format_options,
    add_out_option,
    add_pose_topic_option,
    add_tum_option,
)


def register(subparsers) -> None:
    """Add ``export`` to the ``groundmap`` parser."""
    parser = subparsers.add_parser(
        "export", help="write a session's frames as image files with a poses CSV",
        description="Write every frame of a session as an image (frame_NNNNNN.png) and poses.csv "
                    "(file,x_m,y_m,yaw,stamp_ns), the inverse of `groundmap record images --poses`; "
                    "prints the command that records them back.")
    parser.add_argument("session", type=Path, metavar="SESSION", help=SESSION_HELP)
    add_out_option(parser, required=False, metavar="DIR", help="folder to write the files into")
    add_tum_option(parser, metavar="FILE", help="write the session's poses as a TUM trajectory of base_link in frame "
                                                "map (z up), as `groundmap track --tum` writes them, for evo_ape "
                                                "without alignment")
    parser.add_argument("--poses", choices=("truth", "odometry", "track"), default="truth",
                        help="with --tum: the frames' poses (a simulated drive's truth; default), the robot's "
                             "odometry samples, or a track output's poses")
    add_pose_topic_option(parser, help="with --tum: the pose topic to write")
    add_frame_options(parser)
    add_image_format_options(parser, default="png", help="image files (default: png, the session's decoded pixels "
                                                         "exactly)")
    add_force_option(parser, help="overwrite the files of an earlier export in DIR")
    parser.set_defaults(func=_export_handler)


def _export_handler(args) -> int:
    if args.out is None and args.tum is None:
        raise UserError("export: give --out DIR (images and poses.csv) or --tum FILE (a TUM trajectory), or both")
    if args.tum is not None:
        written = export_tum(args.session, args.tum, which=args.poses, pose_topic=args.pose_topic,
                             camera_extrinsics=args.camera_extrinsics, force=args.force)
        print(f"groundmap: wrote {written} {args.poses} poses to {args.tum} (base_link in frame map)",
              file=sys.stderr)
        if args.out is None:
            return 0
    session, written = export_frames(args.session, args.out, image_format=args.image_format,
                                     jpeg_quality=args.jpeg_quality, force=args.force,
                                     camera_extrinsics=args.camera_extrinsics, max_pose_gap_ms=args.max_pose_gap_ms)
    posed = sum(f.pose is not None for f in session.frames)
    print(f"groundmap: wrote {len(written) - 1} images and {POSES_CSV} ({posed} with a pose) to {args.out}",
          file=sys.stderr)
    print(f"record them back: {record_back_command(session, args.session, args.out, args.image_format)}")
    if not session.mm_per_px:
        print("  (the session does not say its scale: put the pictures' millimetres per pixel for MM_PER_PX)")
    return 0
