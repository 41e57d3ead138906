"""``groundmap export SESSION --out DIR``: a session's frames as image files and a poses CSV (or a TUM file)."""

from __future__ import annotations

import sys
from pathlib import Path

from ..datasets._export import POSES_CSV, export_frames, export_tum, record_back_command
from ..errors import UserError
from ._options import SESSION_HELP, add_frame_options, jpeg_quality


def register(subparsers) -> None:
    """Add ``export`` to the ``groundmap`` parser."""
    parser = subparsers.add_parser(
        "export", help="write a session's frames as image files with a poses CSV",
        description="Write every frame of a session as an image (frame_NNNNNN.png) and poses.csv "
                    "(file,x_m,y_m,yaw,stamp_ns), the inverse of `groundmap record images --poses`; "
                    "prints the command that records them back.")
    parser.add_argument("session", type=Path, metavar="SESSION", help=SESSION_HELP)
    parser.add_argument("--out", type=Path, default=None, metavar="DIR", help="folder to write the files into")
    parser.add_argument("--tum", type=Path, default=None, metavar="FILE",
                        help="write the session's poses as a TUM trajectory of base_link in frame map (z up), as "
                             "`groundmap track --tum` writes them, for evo_ape without alignment")
    parser.add_argument("--poses", choices=("truth", "odometry", "track"), default="truth",
                        help="with --tum: the frames' poses (a simulated drive's truth; default), the robot's "
                             "odometry samples, or a track output's poses")
    parser.add_argument("--pose-topic", default=None, help="with --tum: the pose topic to write")
    add_frame_options(parser)
    parser.add_argument("--format", dest="image_format", choices=("png", "jpeg"), default="png",
                        help="image files (default: png, the session's decoded pixels exactly)")
    parser.add_argument("--jpeg-quality", type=jpeg_quality, default=95, help="JPEG quality 1-100 (default: 95)")
    parser.add_argument("--force", action="store_true", help="overwrite the files of an earlier export in DIR")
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
