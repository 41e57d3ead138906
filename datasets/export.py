"""``groundmap export SESSION --out DIR``: a session's frames as image files and a poses CSV.

The inverse of ``groundmap record images DIR --poses DIR/poses.csv``: every
frame becomes ``frame_NNNNNN.png`` (lossless, the decoded pixels) and one row
``file,x_m,y_m,yaw,stamp_ns`` of ``poses.csv`` (empty pose cells for a frame
without a pose), so a session can be looked at, edited or fed to another
tool, and recorded back. The command that records it back is printed.
"""

from __future__ import annotations

import csv
import io
import sys
from pathlib import Path

import cv2

from .atomic import atomic_path, output_set
from .cli_args import SESSION_HELP, jpeg_quality
from .errors import UserError
from .outputs import check_output_folder, same_file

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
    from .plan import grid_plan

    parts = [f"groundmap record images {folder} --poses {folder / POSES_CSV}"]
    if session.mm_per_px:
        parts.append(f"--mm-per-px {session.mm_per_px:g}")
    if session.role:
        parts.append(f"--role {session.role}")
    plan = grid_plan(session) if session.role == "survey" else None
    if plan is not None and len(plan) == len(session):
        parts.append(f"--grid {plan.columns}x{plan.stops}")
    parts.append(f"--format {'png' if image_format == 'png' else 'jpeg'} --out {source.with_suffix('')}-again.mcap")
    return " ".join(parts)


def register(subparsers) -> None:
    """Add ``export`` to the ``groundmap`` parser."""
    parser = subparsers.add_parser(
        "export", help="write a session's frames as image files with a poses CSV",
        description="Write every frame of a session as an image (frame_NNNNNN.png) and poses.csv "
                    "(file,x_m,y_m,yaw,stamp_ns), the inverse of `groundmap record images --poses`; "
                    "prints the command that records them back.")
    parser.add_argument("session", type=Path, metavar="SESSION", help=SESSION_HELP)
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="folder to write the files into")
    parser.add_argument("--format", dest="image_format", choices=("png", "jpeg"), default="png",
                        help="image files (default: png, the session's decoded pixels exactly)")
    parser.add_argument("--jpeg-quality", type=jpeg_quality, default=95, help="JPEG quality 1-100 (default: 95)")
    parser.add_argument("--force", action="store_true", help="overwrite the files of an earlier export in DIR")
    parser.set_defaults(func=_export_handler)


def _export_handler(args) -> int:
    from .mcap_io import read_session

    if same_file(args.out, args.session) or args.session.resolve().is_relative_to(args.out.resolve()):
        raise UserError(f"--out {args.out}: holds the input {args.session}; export into another folder "
                        "(even --force never writes over an input)")
    session = read_session(args.session)
    names = [frame_name(f.index, args.image_format) for f in session.frames] + [POSES_CSV]
    check_output_folder(args.out, names, force=args.force)
    with output_set():   # every picture and poses.csv, or none of them
        written = export_session(session, args.out, image_format=args.image_format,
                                 jpeg_quality=args.jpeg_quality)
    posed = sum(f.pose is not None for f in session.frames)
    print(f"groundmap: wrote {len(written) - 1} images and {POSES_CSV} ({posed} with a pose) to {args.out}",
          file=sys.stderr)
    print(f"record them back: {record_back_command(session, args.session, args.out, args.image_format)}")
    return 0
