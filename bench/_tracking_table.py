"""The tracking benchmark: the hypothesis tracker on simulated 30 Hz drives, one row per floor.

For each floor (every floor of the suite, and the default dataset's parquet)
the command records (when missing) the grid survey of the floor's dataset
(the map is built from it, as a robot's map would be) and a tracking drive
over the same floor (:func:`datasets.synthetic._drive_sessions.record_tracking_drive`:
odometry with 1 % scale error and a heading walk, a stop, a turn on the spot
through 360°, a fast stretch at 0.5 m/s whose pictures are smeared, an
a run along the map's edge with 30 % of the view past it, an excursion off
the map and back, one kidnap), builds the map with the
default method, follows the drive with ``groundmap track``'s default tracker
and odometry, and scores every frame against the drive's true poses:

- **within 10 mm**: share of the frames from the first confident one on whose
  view lies on the map that are reported confident and within
  :data:`TOLERANCE_MM` of the truth (a frame answered ambiguous or not
  confident counts as not within, never as wrong);
- **confident errors**: frames reported confident while more than
  :data:`TOLERANCE_MM` off (off the map included);
- **frames to recover**: from the first frame after the robot is put down
  (and after it is back on the map) to the first that is confident and right;
- **spans that miss**: every run of scored frames not within, with the event
  it falls in and what the tracker answered there;
- **tracker ms / frames/s**: median and 99th percentile time of a frame's
  locates, and the whole loop's frames per second, without writing a file
  (valid only on an otherwise idle machine).

Results go to ``OUT/tracking.json``, ``OUT/tracking.md`` and a picture per
floor (``OUT/FLOOR.png``), rewritten after each floor; rows of floors not run
this time are kept, so floors can be run one at a time.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..datasets._atomic import atomic_path, output_set
from ..errors import UserError
from ._provenance import provenance

#: The default dataset's floor (the thesis's parquet, at its size), besides the suite's floors.
DEFAULT_FLOOR = "default"
TOLERANCE_MM = 10.0
TRACKING_SECONDS = 60
#: The longest drive the table records (seconds).
MAX_SECONDS = 3600
RECOVERY_TARGET = 15
#: The share (%) of confident frames whose truth the published 95 % ellipse should hold: near 95, neither
#: too cautious nor too bold.
ELLIPSE_TARGET = (90, 98)
DEFAULT_DATA = Path("data") / "tracking"
DEFAULT_OUT = Path("results") / "tracking"


def suite_floors() -> dict[str, dict]:
    """The floors of the packaged suite, each with its recipe, the default dataset's parquet first."""
    from ._matrix import read_toml
    from ._suite import default_suite_path

    floors = {DEFAULT_FLOOR: {"floor": "parquet"}}
    for name, table in read_toml(default_suite_path(), "suite")["floors"].items():
        floors[name] = {"floor": table.get("floor", name), "floor_size_mm": table.get("floor_size_mm")}
    return floors


def prepare_floor(recipe: dict, folder: Path, *, seconds: float, quiet: bool) -> tuple[Path, Path]:
    """The map and the tracking drive of a floor under ``folder``, recorded and built when missing."""
    from ..datasets.synthetic._drive_sessions import record_tracking_drive

    map_file, drive = prepare_map(recipe, folder, quiet=quiet), folder / f"drive-{seconds:g}s-edge.mcap"
    if not drive.exists():
        record_tracking_drive(drive, floor=recipe["floor"], floor_size_mm=recipe.get("floor_size_mm"),
                              duration_s=seconds, progress=not quiet)
    return map_file, drive


def prepare_map(recipe: dict, folder: Path, *, quiet: bool, method: str | None = None) -> Path:
    """``folder/floor.gmap``, built with ``method`` (default: the default method) from the floor's grid survey
    ``folder/grid/`` (the floor's dataset with one query a set and no off-map set), each made when missing:
    the files ``groundmap record synthetic`` and ``groundmap map build`` make."""
    from .. import methods
    from ..datasets._atomic import output_set
    from ..datasets.synthetic._dataset import dataset_plan, planned_frames, record_dataset
    from ._map_build import build_map_file

    grid, map_file = folder / "grid", folder / "floor.gmap"
    floor, size = recipe["floor"], recipe.get("floor_size_mm")
    if not (grid / "survey.mcap").exists():
        print(f"groundmap: recording the {floor} floor's survey into {grid}", file=sys.stderr)
        total = planned_frames(dataset_plan(floor, floor_size_mm=size), offmap=0, queries=1)
        with output_set(), tqdm(total=total, unit="frame", desc="synthetic", file=sys.stderr, leave=False,
                                disable=quiet) as bar:
            record_dataset(grid, floor=floor, queries=1, offmap=0, floor_size_mm=size, progress=bar.update)
    if not map_file.exists():
        print(f"groundmap: building the map {map_file}", file=sys.stderr)
        build_map_file(methods.get(method or methods.DEFAULT_METHOD), grid / "survey.mcap", map_file)
    return map_file


def _events(meta: dict) -> dict[str, dict]:
    return {e["kind"]: e for e in meta.get("events", []) or []}


def kidnap_frame(meta: dict) -> int | None:
    """The first frame after the robot is put down (the drive's ``events``), or None."""
    kidnap = _events(meta).get("kidnap")
    return None if kidnap is None else int(kidnap["frame"])


def off_map_mask(meta: dict, frames: int, key: str = "off_map_frames") -> np.ndarray:
    """Frames whose view leaves the map (the drive's ``off_map_frames``; with ``key``
    ``"beyond_edge_frames"``, more of it than the edge run's share)."""
    mask = np.zeros(frames, bool)
    for first, last in meta.get(key, []) or []:
        mask[first:last + 1] = True
    return mask


def unscored_mask(meta: dict, frames: int) -> np.ndarray:
    """Frames not scored: those with more of the view past the map's edge than the edge run's share (a
    drive recorded before the edge run: every frame whose view leaves the map)."""
    key = "beyond_edge_frames" if "beyond_edge_frames" in meta else "off_map_frames"
    return off_map_mask(meta, frames, key)


def edge_mask(meta: dict, frames: int) -> np.ndarray:
    """Frames of the edge run whose view lies partly past the map's edge (none on an older drive)."""
    mask = np.zeros(frames, bool)
    edge = _events(meta).get("edge")
    if edge is not None:
        mask[edge["first_frame"]:edge["last_frame"] + 1] = True
    return mask & off_map_mask(meta, frames)


def frame_errors(summary, truth: list, gmap) -> np.ndarray:
    """Distance (mm) of each frame's answer to the truth; infinite where no pose was vouched for."""
    from ..methods.tracking._writer import floor_pose

    errors = np.full(len(summary.steps), math.inf)
    for k, (step, pose) in enumerate(zip(summary.steps, truth)):
        if pose is not None and (step.confident or step.estimate.located):
            found = floor_pose(gmap, step.estimate)
            errors[k] = math.hypot(found.x_m - pose.x_m, found.y_m - pose.y_m) * 1000.0
    return errors


#: Squared Mahalanobis radius of the 95 % ellipse of a 2-D normal (χ² with 2 degrees of freedom).
CHI2_95 = 5.991


def ellipse_coverage(summary, truth: list, gmap) -> float | None:
    """Share (%) of the confident frames whose true position lies inside the 95 % ellipse of the published
    covariance (floor metres, the map's floor frame included): 95 when the covariance tells the truth."""
    from ..methods.tracking._writer import floor_covariance, floor_pose

    inside = []
    for step, pose in zip(summary.steps, truth):
        if pose is None or not step.confident or step.covariance is None:
            continue
        found = floor_pose(gmap, step.estimate)
        error = np.array([pose.x_m - found.x_m, pose.y_m - found.y_m])
        cov = floor_covariance(gmap, step.covariance, at=(step.estimate.x_px, step.estimate.y_px))[:2, :2]
        inside.append(float(error @ np.linalg.solve(cov, error)) <= CHI2_95)
    return round(100.0 * float(np.mean(inside)), 2) if inside else None


def _first_right(confident: np.ndarray, right: np.ndarray, start: int | None) -> int | None:
    if start is None:
        return None
    after = np.flatnonzero(confident[start:] & right[start:])
    return int(after[0]) if len(after) else None


def missed_spans(scored: np.ndarray, right: np.ndarray, steps, meta: dict) -> list[dict]:
    """Runs of scored frames not within the tolerance: where, in which event, what was answered."""
    from ..datasets.synthetic._tracking_drive import _frame_spans

    spans = []
    for first, last in _frame_spans(scored & ~right):
        answered = [steps[k].estimate.verdict if steps[k].mode != "lost" else "lost" for k in range(first, last + 1)]
        during = [kind for kind, e in _events(meta).items()
                  if e.get("first_frame", e.get("frame")) - 30 <= last and first <= e.get("last_frame", e.get("frame", 0)) + 30]
        spans.append({"first": first, "last": last, "frames": last - first + 1, "near": during,
                      "answers": {v: answered.count(v) for v in sorted(set(answered))}})
    return spans


def score_run(summary, truth: list, gmap, meta: dict) -> dict:
    """The table's figures of one tracking run against the true poses (see the module docstring)."""
    errors = frame_errors(summary, truth, gmap)
    confident = np.array([bool(s.confident) for s in summary.steps])
    right = errors <= TOLERANCE_MM
    off_map = off_map_mask(meta, len(errors))
    unscored = unscored_mask(meta, len(errors))
    fixed = np.flatnonzero(confident)
    first_fix = int(fixed[0]) if len(fixed) else len(errors)
    scored = (np.arange(len(errors)) >= first_fix) & ~unscored
    edge = scored & edge_mask(meta, len(errors))
    kidnap = kidnap_frame(meta)
    excursion = meta.get("off_map_frames") or []
    back = int(excursion[-1][1]) + 1 if excursion else None
    seconds = np.array([s.seconds * 1e3 for s in summary.steps])
    return {"frames": int(len(errors)), "first_fix": first_fix, "off_map_frames": int(off_map.sum()),
            "unscored_frames": int(unscored.sum()),
            "within_10mm_pct": round(100.0 * float(right[scored].mean()), 2) if scored.any() else 0.0,
            "edge_frames": int(edge.sum()),
            "edge_within_10mm_pct": round(100.0 * float(right[edge].mean()), 2) if edge.any() else None,
            "confident_pct": round(100.0 * float(confident[scored].mean()), 2) if scored.any() else 0.0,
            "confident_errors": int((confident & ~right).sum()),
            "confident_off_map": int((confident & unscored).sum()),
            "ellipse95_pct": ellipse_coverage(summary, truth, gmap),
            "max_confident_error_mm": round(float(errors[confident].max()), 2) if confident.any() else None,
            "median_error_mm": round(float(np.median(errors[np.isfinite(errors)])), 3) if right.any() else None,
            "kidnap_frame": kidnap, "frames_to_recover": _first_right(confident, right, kidnap),
            "back_on_map_frame": back, "frames_to_recover_off_map": _first_right(confident, right, back),
            "lost_frames": int(summary.lost),
            "missed_spans": missed_spans(scored, right, summary.steps, meta),
            "tracker_ms_median": round(float(np.median(seconds)), 3),
            "tracker_ms_p99": round(float(np.percentile(seconds, 99)), 3),
            "frames_per_s": round(summary.fps, 1),
            "error_mm": [round(float(e), 2) if np.isfinite(e) else None for e in errors],
            "events": meta.get("events") or []}


def track_floor(name: str, recipe: dict, folder: Path, *, seconds: float, quiet: bool, picture: Path | None) -> dict:
    """One row: prepare the floor, follow its drive, score it (and draw it to ``picture``)."""
    from .. import methods
    from ..datasets._track_source import read_track_source
    from ..methods import GroundMap
    from ..methods.tracking._bank import HypothesisTracker
    from ..methods.tracking._motion import OdometryMotion
    from ..methods.tracking._run import run_track
    from ._tracking_picture import write_tracking_picture

    map_file, drive = prepare_floor(recipe, folder, seconds=seconds, quiet=quiet)
    gmap = GroundMap.load(map_file)
    method = methods.get(gmap.method, **gmap.config)
    frames, odometry, _, meta = read_track_source(drive)
    if odometry is None:
        raise UserError(f"{drive}: no odometry topic; record the drive again")
    tracker = HypothesisTracker(method, gmap, motion=OdometryMotion(odometry))
    tracker.prepare()   # the map's caches, before the clock
    started = time.perf_counter()
    summary = run_track(frames, tracker, total=len(frames), progress=not quiet)
    if summary.stopped_by == "interrupt":   # a drive cut short is no row: the table keeps its old one
        raise KeyboardInterrupt
    truth = [f.pose for f in frames]
    row = {"floor": name, "method": gmap.method, **score_run(summary, truth, gmap, meta)}
    row["seconds"] = round(time.perf_counter() - started, 1)
    if picture is not None:
        write_tracking_picture(picture, gmap, summary, truth, frame_errors(summary, truth, gmap) <= TOLERANCE_MM,
                               title=f"{name}: {row['within_10mm_pct']:.2f} % within {TOLERANCE_MM:g} mm, "
                                     f"{row['confident_errors']} confident errors")
    return row


def format_table(rows: list[dict]) -> str:
    """The rows as a markdown table, the targets and the spans that miss below it."""
    from ..datasets.synthetic._tracking_drive import EDGE_SHARE, EDGE_WANDER

    def show(value, suffix=""):
        return "-" if value is None else f"{value}{suffix}"

    edge = round(100 * (EDGE_SHARE + EDGE_WANDER))

    head = (f"| floor | frames | within {TOLERANCE_MM:g} mm after the first fix | confident | confident errors "
            "(max mm) | within 10 mm along the edge | frames to recover after the kidnap | after the excursion "
            "off the map | truth inside "
            "the 95 % ellipse | ms per frame (median / p99) | frames/s |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]
    for r in rows:
        lines.append(f"| {r['floor']} | {r['frames']} | {r['within_10mm_pct']:.2f} % | {r['confident_pct']:.1f} % | "
                     f"{r['confident_errors']} ({show(r['max_confident_error_mm'])}) | "
                     f"{show(r.get('edge_within_10mm_pct'), ' %')} | {show(r['frames_to_recover'])} | "
                     f"{show(r['frames_to_recover_off_map'])} | {show(r['ellipse95_pct'], ' %')} | "
                     f"{r['tracker_ms_median']} / {r['tracker_ms_p99']} | "
                     f"{r['frames_per_s']} |")
    lines += ["", f"Targets: ≥ 99 % within {TOLERANCE_MM:g} mm after the first fix (frames with more than "
                  f"{edge:g} % of the view past the map's edge not counted; the edge run's, up to {edge:g} %, counted "
                  f"and also shown apart), no confident error, back to a confident right pose ≤ {RECOVERY_TARGET} frames after "
                  f"a kidnap (floors with repeated prints included), the truth inside the 95 % ellipse in "
                  f"{ELLIPSE_TARGET[0]}–{ELLIPSE_TARGET[1]} % of the confident frames, ≥ 200 "
                  "frames/s and p99 ≤ 5 ms per frame. The ms and frames/s are valid only from a run on an otherwise "
                  "idle machine.", "", "Spans of scored frames not within the tolerance (frame numbers; events "
                  "within a second of them; what the tracker answered):", ""]
    for r in rows:
        for s in r["missed_spans"]:
            answers = ", ".join(f"{v} {n}" for v, n in s["answers"].items())
            lines.append(f"- {r['floor']}: frames {s['first']}–{s['last']} ({s['frames']}), near "
                         f"{', '.join(s['near']) or 'no event'}: {answers}")
    return "\n".join(lines)


def tracking_table(floors: list[str], *, seconds: float = TRACKING_SECONDS, data: Path = DEFAULT_DATA,
                   out: Path = DEFAULT_OUT, force: bool = False, quiet: bool = False) -> tuple[list[dict], str]:
    """Track each floor's drive (:func:`track_floor`) and write ``out``'s table after each one.

    Parameters
    ----------
    floors : list of str
        Names among :func:`suite_floors`.
    seconds : float
        Length of each drive, 40 to :data:`MAX_SECONDS`.
    data : Path
        Where the recordings and maps are kept, one folder per floor.
    out : Path
        The results folder: ``tracking.json``, ``tracking.md`` and a picture per floor; the rows of
        floors not run this time are kept.
    force : bool
        Replace the rows of an existing table (without it, an existing table is refused).
    quiet : bool
        No progress bars.

    Returns
    -------
    rows : list of dict
        This run's rows.
    table : str
        The whole table, in markdown.
    """
    known = suite_floors()
    unknown = [f for f in floors if f not in known]
    if not floors or unknown:
        raise UserError(f"--floors {','.join(floors)}: name floors among {', '.join(known)}")
    if seconds < 40:
        raise UserError(f"--seconds {seconds:g}: a drive needs at least 40 s for its stop, turn, fast "
                        "stretch, excursion and kidnap")
    if seconds > MAX_SECONDS:
        raise UserError(f"--seconds {seconds:g}: at most {MAX_SECONDS} (an hour of 30 Hz frames is "
                        "108,000 pictures a floor); give 40 to 3600")
    if any(p.exists() for p in (out / "tracking.json", out / "tracking.md")) and not force:
        raise UserError(f"{out}: holds a tracking table; pass --force to replace its rows of {','.join(floors)}")
    rows = []
    for name in floors:
        print(f"groundmap: tracking the {name} drive", file=sys.stderr)
        rows.append(track_floor(name, known[name], data / name, seconds=seconds, quiet=quiet,
                                picture=out / f"{name}.png"))
        table = _merge_rows(out, rows, seconds, list(known))
    return rows, table


def _merge_rows(out: Path, rows: list[dict], seconds: float, order: list[str]) -> str:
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
        merged.sort(key=lambda r: order.index(r["floor"]) if r["floor"] in order else len(order))
        table = format_table(merged)
        floors = ",".join(r["floor"] for r in merged)
        with output_set():   # the JSON and the table, both of this run or neither
            with atomic_path(path) as tmp:
                tmp.write_text(json.dumps({"rows": merged, "tolerance_mm": TOLERANCE_MM, "seconds": seconds,
                                           "provenance": provenance()}, indent=1) + "\n")
            with atomic_path(out / "tracking.md") as tmp:
                tmp.write_text(f"# Tracking on simulated drives\n\n`groundmap tracking-table --floors {floors} "
                               f"--seconds {seconds:g} --out {out}`\n\n{table}\n")
    return table
