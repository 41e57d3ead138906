"""``groundmap doctor``: is this session fit to build a map from or to benchmark with?

Each check reads the session the way every other command does
(:func:`datasets._mcap_io.load_bag` and :func:`~datasets._mcap_io.session_from_bag`)
and says what it found, so a problem the doctor reports is one a later command
would have met.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ._mcap_io import load_bag, mixed_roles, session_from_bag


@dataclass
class Check:
    """One finding: its name, whether it passed, and the detail a person needs."""

    name: str
    ok: bool
    detail: str


@dataclass
class DoctorReport:
    """All checks of one session; :attr:`sound` when every check passed."""

    path: str
    checks: list[Check] = field(default_factory=list)

    @property
    def sound(self) -> bool:
        return all(c.ok for c in self.checks)

    def add(self, name: str, ok: bool, detail: str) -> None:
        self.checks.append(Check(name, bool(ok), detail))

    def render(self) -> str:
        lines = [f"{self.path}: {'sound' if self.sound else 'PROBLEMS FOUND'}"]
        lines += [f"  {'ok  ' if c.ok else 'FAIL'}  {c.name}: {c.detail}" for c in self.checks]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"path": self.path, "sound": self.sound, "checks": [asdict(c) for c in self.checks]}


def _increasing(stamps: list[int]) -> tuple[bool, str]:
    diffs = np.diff(np.asarray(stamps, dtype=np.int64))
    back, same = int((diffs < 0).sum()), int((diffs == 0).sum())
    if back or same:
        return False, f"{back} step(s) back in time and {same} repeated stamp(s) among {len(stamps)}"
    return True, f"{len(stamps)} stamps, strictly increasing"


def diagnose(path, *, mm_per_px: float | None = None, image_topic: str | None = None,
             pose_topic: str | None = None, camera_extrinsics=None, max_pose_gap_ms: float | None = None) -> DoctorReport:
    """Check a session file or rosbag2 folder.

    Parameters
    ----------
    path : path-like
    mm_per_px, image_topic, pose_topic, camera_extrinsics, max_pose_gap_ms
        As for :func:`datasets._mcap_io.read_session`.

    Returns
    -------
    DoctorReport

    Raises
    ------
    UserError
        When the file cannot be read as a session at all (missing, empty, not
        MCAP, no image topic): the CLI exits 2.
    """
    bag = load_bag(path)
    session, read = session_from_bag(bag, mm_per_px=mm_per_px, image_topic=image_topic,
                                     pose_topic=pose_topic, require_poses=False, camera_extrinsics=camera_extrinsics,
                                     max_pose_gap_ms=max_pose_gap_ms)
    report = DoctorReport(str(Path(path)))

    if bag.damage:
        first = bag.damage[0][1]
        report.add("file", False, f"{len(bag.damage)} damaged part(s), {bag.lost_bytes} bytes unreadable; "
                                  f"first: {first.describe()} — `groundmap recover` saves the rest")
    elif not bag.complete:
        report.add("file", False, "not finished by its writer (no footer) — `groundmap recover` finishes a copy")
    else:
        report.add("file", True, f"{len(bag.files)} MCAP file(s), complete, every chunk CRC checked")
    if bag.orphans:
        report.add("channels", False, f"{bag.orphans} message(s) belong to a channel whose record was lost")

    image_info = bag.topics[read.image_topic]
    pose_info = bag.topics.get(read.pose_topic) if read.pose_topic else None
    report.add("schemas", pose_info is not None,
               f"images {read.image_topic} ({image_info.schema_name}), "
               + (f"poses {read.pose_topic} ({pose_info.schema_name})" if pose_info else "no pose topic"))

    report.add("images", not read.bad_images,
               f"{read.images} of {image_info.count} decode"
               + (f"; first failure: {read.bad_images[0]}" if read.bad_images else ""))
    sizes = Counter(f.image.shape[:2] for f in session.frames)
    report.add("image size", len(sizes) == 1, _tally(sizes, "size", lambda s: f"{s[1]}×{s[0]}"))
    depths = Counter(_depth(f.image) for f in session.frames)
    report.add("image depth", len(depths) == 1, _tally(depths, "depth", str))   # gray mixed with colour

    if pose_info is not None:
        report.add("poses", not read.bad_poses and read.poses > 0,
                   f"{read.poses} of {pose_info.count} decode"
                   + (f"; first failure: {read.bad_poses[0]}" if read.bad_poses else ""))
        report.add("pairing", read.unpaired == 0,
                   f"{len(session) - read.unpaired} of {len(session)} images have a pose at their stamp "
                   f"(interpolated; gaps up to {read.max_gap_ns / 1e6:g} ms); {read.describe_reading()}")
        ok, detail = _increasing(read.pose_stamps)
        report.add("pose stamps", ok, detail)
    ok, detail = _increasing([f.stamp_ns for f in session.frames])
    report.add("image stamps", ok, detail)

    mixed = mixed_roles(bag)
    if not mixed:
        _check_plan(report, session)
    if session.mm_per_px is not None:
        report.add("scale", True, f"{session.mm_per_px:g} mm/px (from {read.mm_per_px_source})")
    else:
        report.add("scale", False, "unknown: the file has no groundmap metadata; pass --mm-per-px")
    report.add("role", not mixed, f"its files are different sessions ({mixed}); give one file" if mixed else
               session.role or "not recorded (fine for bags from other tools)")
    return report


def _check_plan(report: DoctorReport, session) -> None:
    """A stored grid must fit the frames (count, and poses near its stops); a free path has no grid."""
    from ..errors import UserError
    from ._plan import grid_plan

    if session.role not in ("survey", ""):
        return
    stored = session.meta.get("plan") or session.meta.get("grid")
    try:
        plan = grid_plan(session)
    except UserError as exc:
        report.add("plan", False, f"{exc}")
        return
    if plan is None:
        report.add("plan", True, "a free path (no grid plan): `map build` mosaics it from its poses")
        return
    if len(plan) != len(session):
        report.add("plan", False, f"the stored grid is {plan.columns}×{plan.stops} = {len(plan)} stops but the "
                                  f"session has {len(session)} frames; `map build` refuses it — record again with "
                                  "the right grid, or with --poses and no --grid (a free path)")
        return
    poses = session.poses_array()
    nominal = np.array([[plan.nominal_pose(k).x_m, plan.nominal_pose(k).y_m] for k in range(len(plan))])
    posed = ~np.isnan(poses[:, 0])
    off_mm = np.hypot(*(poses[posed, :2] - nominal[posed]).T) * 1000.0 if posed.any() else np.zeros(0)
    far = int((off_mm > min(plan.column_step_mm, plan.stop_step_mm) / 2).sum())
    source = "stored" if stored else "fitted to the poses"
    report.add("plan", far == 0,
               f"grid of {plan.columns}×{plan.stops} stops ({source}) for {len(session)} frames"
               + (f"; {far} pose(s) lie more than half a step from their stop" if far else ""))


def _depth(image: np.ndarray) -> str:
    return "gray" if image.ndim == 2 else "colour"


def _tally(counts: Counter, what: str, show) -> str:
    """``all X`` or ``3 different sizes: X (5), Y (1), ...``."""
    if len(counts) == 1:
        return f"all {show(next(iter(counts)))}"
    return f"{len(counts)} different {what}s: " + ", ".join(f"{show(k)} ({n})" for k, n in counts.most_common())
