"""A session's frames as image files and a poses CSV, its poses as a TUM trajectory (``groundmap export``).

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
from pathlib import Path

import cv2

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
    from ._frames import Mount, floor_to_base
    from ._mcap_io import load_bag, session_from_bag, topic_poses, warn_about
    from ._track_source import named_pose_topic, only_odometry_topic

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
        topic = pose_topic or (named_pose_topic(bag) if which == "track"
                               else only_odometry_topic(bag, flag="--pose-topic"))
        if topic is None:
            wanted = "pose topic named by its groundmap record" if which == "track" else "nav_msgs/msg/Odometry topic"
            raise UserError(f"{path}: no {wanted}; pass --pose-topic")
        poses, report = topic_poses(bag, topic, camera_extrinsics=camera_extrinsics)
    mount = report.mount or camera_extrinsics or Mount()
    return [(stamp, floor_to_base(pose, mount)) for stamp, pose in poses], f"{which} poses of {path}"


def export_frames(session_path, out, *, image_format: str = "png", jpeg_quality: int = 95, force: bool = False,
                  camera_extrinsics=None, max_pose_gap_ms: float | None = None):
    """Export the session at ``session_path`` into the folder ``out`` (:func:`export_session`), all or nothing.

    Refuses a folder that holds the input (even with ``force``) and earlier export files without ``force``.

    Returns
    -------
    session : Session
        The session read (``camera_extrinsics`` and ``max_pose_gap_ms`` as :func:`datasets.read_session`'s).
    written : list of Path
        The image files, then ``poses.csv``.
    """
    from ._mcap_io import read_session

    session_path, out = Path(session_path), Path(out)
    if same_file(out, session_path) or session_path.resolve().is_relative_to(out.resolve()):
        raise UserError(f"--out {out}: holds the input {session_path}; export into another folder "
                        "(even --force never writes over an input)")
    session = read_session(session_path, camera_extrinsics=camera_extrinsics, max_pose_gap_ms=max_pose_gap_ms)
    names = [frame_name(f.index, image_format) for f in session.frames] + [POSES_CSV]
    check_output_folder(out, names, force=force)
    with output_set():   # every picture and poses.csv, or none of them
        written = export_session(session, out, image_format=image_format, jpeg_quality=jpeg_quality)
    return session, written


def export_tum(session_path, tum, *, which: str = "truth", pose_topic: str | None = None, camera_extrinsics=None,
               force: bool = False) -> int:
    """Write the ``which`` poses of a session as the TUM trajectory ``tum`` (base_link in frame ``map``).

    Parameters
    ----------
    session_path : path-like
        The session.
    tum : path-like
        The file to write; an existing one only with ``force``, never an input.
    which, pose_topic, camera_extrinsics
        As :func:`tum_poses` takes them.

    Returns
    -------
    int
        How many poses were written.
    """
    from ._outputs import check_output
    from ._tum import write_tum

    check_output(tum, force=force, inputs=[session_path], option="--tum", example="truth.tum")
    poses, what = tum_poses(session_path, which, pose_topic=pose_topic, camera_extrinsics=camera_extrinsics)
    write_tum(tum, poses, comment=f"groundmap export --tum: {what}, base_link in frame map (z up)")
    return len(poses)
