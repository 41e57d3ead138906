"""The tracking benchmark: the hypothesis tracker on simulated 30 Hz drives, one row per floor.

For each floor the command records (when missing) the thesis's grid survey
(the map is built from it, as a robot's map would be) and a tracking drive
of the same floor (``groundmap record synthetic --path serpentine
--tracking-seconds``: odometry with 1 % scale error and a heading walk, a
stop, a turn on the spot and one kidnap), builds the map with the default
method, follows the drive with ``groundmap track``'s default tracker and
odometry, and scores every frame against the drive's true poses:

- **within 10 mm**: share of the frames after the first
  :data:`WARM_UP_FRAMES` whose reported pose is within
  :data:`TOLERANCE_MM` of the truth (a frame reported lost counts as wrong);
- **confident errors**: frames reported confident while more than
  :data:`TOLERANCE_MM` off;
- **frames to recover**: from the first frame after the robot is put down
  to the first that is confident and right again;
- **tracker locate ms**: median time of the windowed locate of the frames
  confirmed in their window; **frames/s**: the whole loop (motion, locates,
  relocalisation), without writing a file.

Results go to ``OUT/tracking.json`` and ``OUT/tracking.md``, rewritten after each floor; rows of
floors not run this time are kept, so floors can be run one at a time (or in parallel).
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from groundmap.datasets.errors import UserError

#: The floors of the table: the thesis's parquet, the repeating laminate, the anti-slip ring concrete.
DEFAULT_FLOORS = ("parquet", "laminate", "ring_concrete")
TOLERANCE_MM = 10.0
WARM_UP_FRAMES = 30
TRACKING_SECONDS = 130
RECOVERY_TARGET = 15
DEFAULT_DATA = Path("data") / "tracking"
DEFAULT_OUT = Path("results") / "tracking"


def register(subparsers) -> None:
    """Add the ``tracking-table`` sub-command."""
    t = subparsers.add_parser(
        "tracking-table", help="the hypothesis tracker on simulated drives: a table per floor",
        description="Record (when missing) a grid survey and a 30 Hz tracking drive per floor (odometry drift, "
                    "a stop, a turn on the spot, one kidnap), build each map with the default method, follow "
                    f"the drive with odometry and report per floor: % of frames after the first {WARM_UP_FRAMES} "
                    f"within {TOLERANCE_MM:g} mm, confident frames more than {TOLERANCE_MM:g} mm off, frames to "
                    "recover after the kidnap, the tracker's median locate ms and frames/s.")
    t.add_argument("--floors", default=",".join(DEFAULT_FLOORS),
                   help=f"comma-separated floors (default: {','.join(DEFAULT_FLOORS)})")
    t.add_argument("--data", type=Path, default=DEFAULT_DATA,
                   help=f"where the recordings and maps are kept, one folder per floor (default: {DEFAULT_DATA})")
    t.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"results folder (default: {DEFAULT_OUT})")
    t.add_argument("--force", action="store_true", help="overwrite the results in --out")
    t.add_argument("--json", action="store_true", help="print the rows as JSON")
    t.add_argument("--quiet", action="store_true", help="no progress bars")
    t.set_defaults(func=tracking_table_command)


def prepare_floor(floor: str, folder: Path, *, quiet: bool) -> tuple[Path, Path]:
    """The map and the tracking drive of ``floor`` under ``folder``, recorded and built when missing."""
    from .main import main

    grid, drive, map_file = folder / "grid", folder / "drive", folder / "floor.gmap"
    progress = ["--quiet"] if quiet else []
    steps = [(grid / "survey.mcap", ["record", "synthetic", "--floor", floor, "--queries", "10", "--offmap", "0",
                                     "--out", str(grid)]),
             (drive / "tracking.mcap", ["record", "synthetic", "--floor", floor, "--path", "serpentine",
                                        "--tracking-seconds", str(TRACKING_SECONDS), "--queries", "10",
                                        "--offmap", "0", "--out", str(drive)]),
             (map_file, ["map", "build", "--survey", str(grid / "survey.mcap"), "--out", str(map_file)])]
    for made, command in steps:
        if not made.exists():
            status = main(command + (progress if command[0] == "record" else []))
            if status != 0:
                raise UserError(f"`groundmap {' '.join(command)}` failed (exit status {status})")
    return map_file, drive / "tracking.mcap"


def kidnap_frame(meta: dict) -> int | None:
    """The first frame after the robot is put down (the drive's ``events``), or None."""
    for event in meta.get("events", []) or []:
        if event.get("kind") == "kidnap":
            return int(event["frame"])
    return None


def score_run(summary, truth: list, gmap, kidnap: int | None) -> dict:
    """The table's figures of one tracking run against the true poses (see the module docstring)."""
    from groundmap.methods.tracking.tracker import TRACK
    from groundmap.methods.tracking.writer import floor_pose

    errors = []
    for step, pose in zip(summary.steps, truth):
        if step.estimate.located and pose is not None:
            found = floor_pose(gmap, step.estimate)
            errors.append(math.hypot(found.x_m - pose.x_m, found.y_m - pose.y_m) * 1000.0)
        else:
            errors.append(math.inf)
    errors = np.array(errors)
    confident = np.array([bool(s.confident) for s in summary.steps])
    right = errors <= TOLERANCE_MM
    scored = slice(WARM_UP_FRAMES, None)
    recover = None
    if kidnap is not None:
        after = np.flatnonzero(confident[kidnap:] & right[kidnap:])
        recover = int(after[0]) if len(after) else None
    track_ms = [s.seconds * 1e3 for s in summary.steps if s.mode == TRACK]
    return {"frames": int(len(errors)), "within_10mm_pct": round(100.0 * float(right[scored].mean()), 2),
            "confident_pct": round(100.0 * float(confident[scored].mean()), 2),
            "confident_errors": int((confident & ~right).sum()),
            "max_confident_error_mm": round(float(errors[confident].max()), 2) if confident.any() else None,
            "median_error_mm": round(float(np.median(errors[np.isfinite(errors)])), 3),
            "kidnap_frame": kidnap, "frames_to_recover": recover,
            "lost_frames": int(summary.lost), "global_searches": int(sum(bool(s.fallback) or s.mode == "global"
                                                                        for s in summary.steps)),
            "tracker_locate_ms": round(float(np.median(track_ms)), 3) if track_ms else None,
            "frames_per_s": round(summary.fps, 1)}


def track_floor(floor: str, folder: Path, *, quiet: bool) -> dict:
    """One row: prepare the floor, follow its drive, score it."""
    from groundmap import methods
    from groundmap.methods import GroundMap
    from groundmap.methods.tracking.bank import HypothesisTracker, crop_shape
    from groundmap.methods.tracking.motion import OdometryMotion
    from groundmap.methods.tracking.run import run_track

    from .track_cli import read_track_source

    map_file, drive = prepare_floor(floor, folder, quiet=quiet)
    gmap = GroundMap.load(map_file)
    method = methods.get(gmap.method, **gmap.config)
    frames, odometry, _, meta = read_track_source(drive)
    if odometry is None:
        raise UserError(f"{drive}: no odometry topic; record the drive again")
    h, w = crop_shape(gmap.frame_size)
    method.locate(gmap, np.ascontiguousarray(gmap.gray[:h, :w]))   # the searcher's caches, before the clock
    tracker = HypothesisTracker(method, gmap, motion=OdometryMotion(odometry))
    started = time.perf_counter()
    summary = run_track(frames, tracker, total=len(frames), progress=not quiet)
    row = {"floor": floor, "method": gmap.method, **score_run(summary, [f.pose for f in frames], gmap,
                                                              kidnap_frame(meta))}
    row["seconds"] = round(time.perf_counter() - started, 1)
    return row


def format_table(rows: list[dict]) -> str:
    """The rows as a markdown table, the issue's targets beside it."""
    def show(value, suffix=""):
        return "-" if value is None else f"{value}{suffix}"

    head = (f"| floor | frames | within {TOLERANCE_MM:g} mm after {WARM_UP_FRAMES} | confident | confident errors "
            "(max mm) | frames to recover | lost frames | tracker locate ms | frames/s |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r['floor']} | {r['frames']} | {r['within_10mm_pct']:.2f} % | {r['confident_pct']:.1f} % | "
                     f"{r['confident_errors']} ({show(r['max_confident_error_mm'])}) | "
                     f"{show(r['frames_to_recover'])} | {r['lost_frames']} | {show(r['tracker_locate_ms'])} | "
                     f"{r['frames_per_s']} |")
    lines += ["", f"Targets (issue 18): ≥ 99 % within {TOLERANCE_MM:g} mm, no confident error, recovery ≤ "
                  f"{RECOVERY_TARGET} frames, tracker locate ≤ 1 ms, ≥ 200 frames/s."]
    return "\n".join(lines)


def tracking_table_command(args) -> int:
    floors = [f.strip() for f in args.floors.split(",") if f.strip()]
    if not floors:
        raise UserError("--floors: name at least one floor")
    outputs = [args.out / "tracking.json", args.out / "tracking.md"]
    if any(p.exists() for p in outputs) and not args.force:
        raise UserError(f"{args.out}: holds a tracking table; pass --force to replace its rows of {args.floors}")
    rows = []
    for floor in floors:
        print(f"groundmap: tracking the {floor} drive", file=sys.stderr)
        rows.append(track_floor(floor, args.data / floor, quiet=args.quiet))
        table = _merge_rows(args.out, rows)
    print(json.dumps(rows, indent=1) if args.json else table)
    return 0


def _merge_rows(out: Path, rows: list[dict]) -> str:
    """Write ``rows`` into OUT's table, keeping the rows of other floors (under a lock: runs of other
    floors may write at the same time); returns the table."""
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".tracking.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        path = out / "tracking.json"
        kept = json.loads(path.read_text())["rows"] if path.exists() else []
        ours = {r["floor"] for r in rows}
        merged = [r for r in kept if r["floor"] not in ours] + rows
        order = {f: k for k, f in enumerate(DEFAULT_FLOORS)}
        merged.sort(key=lambda r: order.get(r["floor"], len(order)))
        path.write_text(json.dumps({"rows": merged, "tolerance_mm": TOLERANCE_MM,
                                    "warm_up_frames": WARM_UP_FRAMES}, indent=1) + "\n")
        table = format_table(merged)
        floors = ",".join(r["floor"] for r in merged)
        (out / "tracking.md").write_text(f"# Tracking on simulated drives\n\n`groundmap tracking-table --floors "
                                         f"{floors} --out {out}`\n\n{table}\n")
    return table
