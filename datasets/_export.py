"""``groundmap export SESSION --out DIR``: a session's frames as image files and a poses CSV.

The inverse of ``groundmap record images DIR --poses DIR/poses.csv``: every
frame becomes ``frame_NNNNNN.png`` (lossless, the decoded pixels) and one row
``file,x_m,y_m,yaw,stamp_ns`` of ``poses.csv`` (empty pose cells for a frame
without a pose), so a session can be looked at, edited or fed to another
tool, and recorded back. The command that records it back is printed.
``--tum FILE`` writes the session's poses (its truth, its odometry or a
track output's poses) as a TUM trajectory of ``base_link`` in frame ``map``,
the frame ``groundmap track --tum`` writes, for ``evo_ape`` unaligned.
"""

from __future__ import annotations

import csv
import io
import sys
from pathlib import Path

import cv2

from ..cli._options import SESSION_HELP, add_frame_options, jpeg_quality
from ..errors import UserError
from ._atomic import atomic_path, output_set
from ._outputs import check_output_folder, same_file

POSES_CSV = "poses.csv"


def frame_name(index: int, image_format: str) -> str:
    """The file name of frame ``index``."""
    return f"frame_{index:06d}.{'png' if image_format == 'png' else 'jpg'}"


def _pose_rows(session, image_format: str) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["file", "x_m", "y_m", "yaw", "stamp_ns"])
    for frame in session.frames:
        pose = frame.pose
        cells = ["", "", ""] if pose is None else [repr(pose.x_m), repr(pose.y_m), repr(pose.yaw)]
        writer.writerow([frame_name(frame.index, image_format), *cells, int(frame.stamp_ns)])
    return out.getvalue()


def export_session(session, folder, *, image_format: str = "png", jpeg_quality: int = 95) -> list[Path]:
    """Write every frame of ``session`` into ``folder`` as an image, and ``poses.csv``; return the paths.

    Each file is written atomically (a temporary name, then renamed).
    """
    folder = Path(folder)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)] if image_format == "jpeg" else []
    written = []
    for frame in session.frames:
        ok, encoded = cv2.imencode(".png" if image_format == "png" else ".jpg", frame.image, params)
        if not ok:   # pragma: no cover - OpenCV encodes any uint8 image
            raise UserError(f"frame {frame.index}: OpenCV could not encode it")
        path = folder / frame_name(frame.index, image_format)
        with atomic_path(path) as tmp:
            tmp.write_bytes(encoded.tobytes())
        written.append(path)
    with atomic_path(folder / POSES_CSV) as tmp:
        tmp.write_text(_pose_rows(session, image_format), encoding="utf-8")
    return [*written, folder / POSES_CSV]


def record_back_command(session, source: Path, folder: Path, image_format: str) -> str:
    """The ``groundmap record images`` line that makes a session like ``session`` from the export."""
    from ._plan import grid_plan

    parts = [f"groundmap record images {folder} --poses {folder / POSES_CSV}"]
    # a bag that does not say its scale needs one given: the line says where
    parts.append(f"--mm-per-px {session.mm_per_px:g}" if session.mm_per_px else "--mm-per-px MM_PER_PX")
    if session.role:
        parts.append(f"--role {session.role}")
    plan = grid_plan(session) if session.role == "survey" else None
    if plan is not None and len(plan) == len(session):
        parts.append(f"--grid {plan.columns}x{plan.stops}")
    parts.append(f"--format {'png' if image_format == 'png' else 'jpeg'} --out {source.with_suffix('')}-again.mcap")
    return " ".join(parts)


def tum_poses(path, which: str, *, pose_topic=None, camera_extrinsics=None) -> tuple[list, str]:
    """``(stamp_ns, base_link pose in map)`` of a session's ``which`` poses, and what they are.

    ``truth``: the frames' poses (a simulated drive's true ones); ``odometry``: the robot's
    ``nav_msgs/msg/Odometry`` samples; ``track``: a ``groundmap track`` output's pose topic.
    """
    from ..cli._info import named_pose_topic
    from ._frames import Mount, floor_to_base
    from ._mcap_io import load_bag, session_from_bag, topic_poses, warn_about

    bag = load_bag(path)
    if which == "truth":
        session, report = session_from_bag(bag, pose_topic=pose_topic or named_pose_topic(bag), require_poses=True,
                                           camera_extrinsics=camera_extrinsics)
        warn_about(bag, report)
        if "true_poses" in session.meta:
            from .synthetic._drive_sessions import true_pose_session

            session = true_pose_session(session)
        poses = [(f.stamp_ns, f.pose) for f in session.frames if f.pose is not None]
    else:
        topic = pose_topic or (named_pose_topic(bag) if which == "track" else _only_odometry(bag))
        if topic is None:
            wanted = "pose topic named by its groundmap record" if which == "track" else "nav_msgs/msg/Odometry topic"
            raise UserError(f"{path}: no {wanted}; pass --pose-topic")
        poses, report = topic_poses(bag, topic, camera_extrinsics=camera_extrinsics)
    mount = report.mount or camera_extrinsics or Mount()
    return [(stamp, floor_to_base(pose, mount)) for stamp, pose in poses], f"{which} poses of {path}"


def _only_odometry(bag) -> str | None:
    found = sorted(t for t, info in bag.topics.items() if info.schema_name == "nav_msgs/msg/Odometry")
    if len(found) > 1:
        raise UserError(f"{bag.path}: several odometry topics ({', '.join(found)}); pass --pose-topic")
    return found[0] if found else None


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
    from ._mcap_io import read_session

    if args.out is None and args.tum is None:
        raise UserError("export: give --out DIR (images and poses.csv) or --tum FILE (a TUM trajectory), or both")
    if args.tum is not None:
        _export_tum(args)
        if args.out is None:
            return 0
    if same_file(args.out, args.session) or args.session.resolve().is_relative_to(args.out.resolve()):
        raise UserError(f"--out {args.out}: holds the input {args.session}; export into another folder "
                        "(even --force never writes over an input)")
    session = read_session(args.session, camera_extrinsics=args.camera_extrinsics,
                           max_pose_gap_ms=args.max_pose_gap_ms)
    names = [frame_name(f.index, args.image_format) for f in session.frames] + [POSES_CSV]
    check_output_folder(args.out, names, force=args.force)
    with output_set():   # every picture and poses.csv, or none of them
        written = export_session(session, args.out, image_format=args.image_format,
                                 jpeg_quality=args.jpeg_quality)
    posed = sum(f.pose is not None for f in session.frames)
    print(f"groundmap: wrote {len(written) - 1} images and {POSES_CSV} ({posed} with a pose) to {args.out}",
          file=sys.stderr)
    print(f"record them back: {record_back_command(session, args.session, args.out, args.image_format)}")
    if not session.mm_per_px:
        print("  (the session does not say its scale: put the pictures' millimetres per pixel for MM_PER_PX)")
    return 0


def _export_tum(args) -> None:
    from ._outputs import check_output
    from ._tum import write_tum

    check_output(args.tum, force=args.force, inputs=[args.session], option="--tum", example="truth.tum")
    poses, what = tum_poses(args.session, args.poses, pose_topic=args.pose_topic,
                            camera_extrinsics=args.camera_extrinsics)
    write_tum(args.tum, poses, comment=f"groundmap export --tum: {what}, base_link in frame map (z up)")
    print(f"groundmap: wrote {len(poses)} {args.poses} poses to {args.tum} (base_link in frame map)", file=sys.stderr)
