"""The hypothesis tracker timed on a recorded drive: milliseconds per frame and frames per second.

``groundmap track``'s default tracker follows a 30 Hz tracking drive of the
survey's own floor (:func:`datasets.synthetic._drive_sessions.record_tracking_drive`,
recorded beside the survey when missing) with the drive's odometry, in this
one process, no file written; every frame's ``step`` is timed. Only a
synthetic survey names the floor a drive can be recorded on; for another
survey the measurement is skipped with its reason.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..._parallel import one_opencv_thread
from ...datasets._plan import SurveyPlan
from ...datasets._session import Session

#: Length of the timed drive: a stop, a turn through 360°, a fast stretch, an excursion, a kidnap.
DRIVE_SECONDS = 40.0


def drive_for(survey_path, survey: Session, *, progress: bool = True) -> Path | None:
    """The tracking drive of a synthetic survey's floor, beside the survey (recorded when missing);
    None when the survey does not say which floor it saw."""
    from ...datasets.synthetic._drive_sessions import record_tracking_drive

    meta = survey.meta
    if "floor" not in meta or "seed" not in meta:
        return None
    path = Path(survey_path).parent / f"tracking-drive-{DRIVE_SECONDS:g}s.mcap"
    if not path.exists():
        plan = meta.get("plan")
        record_tracking_drive(path, floor=str(meta["floor"]), seed=int(meta["seed"]),
                              plan=SurveyPlan.from_dict(plan) if isinstance(plan, dict) else None,
                              floor_size_mm=meta.get("floor_size_mm"), duration_s=DRIVE_SECONDS, progress=progress)
    return path


def hypothesis_tracking_speed(method, gmap, survey_path, survey: Session, *, progress: bool = True) -> dict:
    """:func:`time_drive` on the survey's drive (:func:`drive_for`), or ``skipped`` with the reason."""
    drive = drive_for(survey_path, survey, progress=progress)
    if drive is None:
        return {"skipped": "the survey is not synthetic: no drive of its floor can be recorded"}
    return time_drive(method, gmap, drive)


def time_drive(method, gmap, drive) -> dict:
    """Median and 99th-percentile ms per frame and frames/s of the hypothesis tracker on ``drive``
    (a recorded session with odometry), in this process.

    Returns
    -------
    dict
        ``drive``, ``frames``, ``median_ms``, ``p99_ms``, ``frames_per_s``,
        ``confident_pct`` (a check that it tracked).
    """
    from ...datasets._track_source import read_track_source
    from ...methods.tracking._bank import HypothesisTracker
    from ...methods.tracking._motion import OdometryMotion

    frames, odometry, _, _ = read_track_source(drive)
    tracker = HypothesisTracker(method, gmap, motion=OdometryMotion(odometry))
    tracker.prepare()   # the map's caches, before the clock
    times, confident = [], 0
    with one_opencv_thread():
        start = time.perf_counter()
        for frame in frames:
            begun = time.perf_counter()
            step = tracker.step(frame.image, frame.stamp_ns)
            times.append(time.perf_counter() - begun)
            confident += bool(step.confident)
        total = time.perf_counter() - start
    ms = np.array(times) * 1e3
    return {"drive": str(drive), "frames": len(frames), "median_ms": round(float(np.median(ms)), 3),
            "p99_ms": round(float(np.percentile(ms, 99)), 3), "frames_per_s": round(len(frames) / total, 1),
            "confident_pct": round(100.0 * confident / len(frames), 1)}
