"""``groundmap info``: what a session file, rosbag2 folder or track output holds, for people and as JSON."""

from __future__ import annotations

import json
from pathlib import Path

from ..datasets._track_source import metadata_value, named_pose_topic
from ..errors import UserError, plain_warnings
from ._options import SESSION_HELP, add_json_option, add_topic_options


def register_info(subparsers) -> None:
    """``info``."""
    parser = subparsers.add_parser(
        "info", help="describe a session file or rosbag2 folder",
        description="Topics, types, frame count, image size, scale, role and pose extent of a session.")
    parser.add_argument("path", type=Path, metavar="SESSION", help=SESSION_HELP)
    add_json_option(parser)
    add_topic_options(parser)
    parser.set_defaults(func=_info_handler)


def session_summary(bag, session, report) -> dict:
    """The facts ``groundmap info`` shows, as a JSON-ready dict."""
    import numpy as np

    first = session.frames[0].image
    poses = session.poses_array()
    posed = poses[~np.isnan(poses[:, 0])]
    return {
        **_file_summary(bag), "image_topic": report.image_topic, "pose_topic": report.pose_topic,
        "frames": len(session), "frames_with_pose": int(len(posed)),
        "skipped_images": len(report.bad_images),
        "width": int(first.shape[1]), "height": int(first.shape[0]),
        "channels": 1 if first.ndim == 2 else int(first.shape[2]),
        "mm_per_px": session.mm_per_px, "mm_per_px_source": report.mm_per_px_source,
        "role": session.role, "pose_extent": _extent(posed),
        "pose_reading": report.reading if report.pose_topic else None,
        "pose_reading_detail": report.describe_reading() if report.pose_topic else None,
        "meta": session.meta,
    }


def _file_summary(bag) -> dict:
    return {"path": str(bag.path), "files": [str(f) for f in bag.files], "profile": bag.profile,
            "complete": bag.complete, "lost_bytes": bag.lost_bytes,
            "topics": [t.to_dict() for t in sorted(bag.topics.values(), key=lambda t: t.topic)]}


def _extent(posed) -> dict | None:
    """The x, y (m) and yaw (degrees) ranges of an ``(n, 3)`` array of poses, None when there are none."""
    import numpy as np

    if not len(posed):
        return None
    return {"x_min_m": float(posed[:, 0].min()), "x_max_m": float(posed[:, 0].max()),
            "y_min_m": float(posed[:, 1].min()), "y_max_m": float(posed[:, 1].max()),
            "yaw_min_deg": float(np.degrees(posed[:, 2].min())), "yaw_max_deg": float(np.degrees(posed[:, 2].max()))}


def track_summary(bag, pose_topic: str | None) -> dict:
    """What ``groundmap info`` shows of a ``groundmap track`` output: its poses over time, not the one
    map picture it also holds."""
    import numpy as np

    from ..datasets._session_decode import decode_topic

    if pose_topic is None:
        raise UserError(f"{bag.path}: a track file without its pose topic; name it with --pose-topic "
                        f"(topics: {', '.join(sorted(bag.topics))})")
    samples = [(stamp, m.pose) for stamp, m in decode_topic(bag, pose_topic, [])]   # as the file has them
    stamps = [stamp for stamp, _ in samples]
    posed = np.array([(p.x_m, p.y_m, p.yaw) for _, p in samples], float).reshape(-1, 3)
    return {**_file_summary(bag), "role": "track", "image_topic": None, "pose_topic": pose_topic,
            "poses": len(samples), "seconds": (max(stamps) - min(stamps)) / 1e9 if stamps else 0.0,
            "pose_extent": _extent(posed), "method": metadata_value(bag, "method")}

def _print_file(s: dict) -> None:
    """The lines of ``groundmap info`` every file has: its name, state and topics."""
    print(s["path"])
    state = "complete" if s["complete"] else "NOT finished by its writer"
    if s["lost_bytes"]:
        state += f", {s['lost_bytes']} bytes unreadable"
    print(f"  file:    {', '.join(s['files'])} ({s['profile'] or 'no'} profile, {state})")
    print("  topics:")
    for t in s["topics"]:
        mark = {"image": "  <- images" if t["topic"] == s["image_topic"] else "",
                "pose": "  <- poses" if t["topic"] == s["pose_topic"] else ""}.get(t["kind"], "")
        print(f"    {t['topic']}  {t['type'] or '(no schema)'} [{t['encoding']}]  {t['count']} msgs{mark}")


def _print_extent(e: dict | None) -> None:
    if e:
        print(f"  poses:   x {e['x_min_m']:.3f}..{e['x_max_m']:.3f} m, y {e['y_min_m']:.3f}..{e['y_max_m']:.3f} m, "
              f"yaw {e['yaw_min_deg']:.2f}..{e['yaw_max_deg']:.2f}°")


def _print_track(s: dict) -> None:
    _print_file(s)
    print(f"  track:   {s['poses']} poses on {s['pose_topic']} over {s['seconds']:.1f} s"
          + (f" (method {s['method']})" if s["method"] else ""))
    _print_extent(s["pose_extent"])


def _print_summary(s: dict) -> None:
    _print_file(s)
    print(f"  frames:  {s['frames']} ({s['frames_with_pose']} with a pose"
          + (f", {s['skipped_images']} undecodable skipped" if s["skipped_images"] else "") + ")")
    print(f"  image:   {s['width']}×{s['height']}, {'gray' if s['channels'] == 1 else 'colour'}")
    scale = f"{s['mm_per_px']:g} mm/px (from {s['mm_per_px_source']})" if s["mm_per_px"] else \
        "unknown (pass --mm-per-px)"
    print(f"  scale:   {scale}")
    print(f"  role:    {s['role'] or 'unknown'}")
    _print_extent(s["pose_extent"])
    if s.get("pose_reading_detail"):
        print(f"  frames:  {s['pose_reading_detail']}")
    for key in ("floor", "seed", "plan"):
        if key in s["meta"]:
            print(f"  {key}:{' ' * (7 - len(key))}{s['meta'][key]}")


def _info_handler(args) -> int:
    from ..datasets._mcap_io import load_bag, session_from_bag, warn_about

    with plain_warnings():
        bag = load_bag(args.path)
        if metadata_value(bag, "role") == "track" and args.image_topic is None:
            summary = track_summary(bag, args.pose_topic or named_pose_topic(bag))
            if args.json:
                print(json.dumps(summary, default=str))
            else:
                _print_track(summary)
            return 0
        session, report = session_from_bag(bag, mm_per_px=args.mm_per_px, image_topic=args.image_topic,
                                           pose_topic=args.pose_topic or named_pose_topic(bag),
                                           require_poses=False, camera_extrinsics=args.camera_extrinsics,
                                           max_pose_gap_ms=args.max_pose_gap_ms)
        warn_about(bag, report)
    summary = session_summary(bag, session, report)
    if args.json:
        print(json.dumps(summary, default=str))
    else:
        _print_summary(summary)
    return 0
