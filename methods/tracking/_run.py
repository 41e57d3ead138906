"""Drive a :class:`~methods.tracking._tracker.Tracker` over frames: read ahead, write, summarise."""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from ..._parallel import one_opencv_thread
from ...datasets._atomic import interrupts_deferred
from ...datasets._session import Frame, Pose
from ...datasets._sources import FrameSource
from .. import Estimate, GroundMap
from ._tracker import GLOBAL, LOST, TRACK, WIDE, Step, Tracker
from ._writer import TrackWriter, floor_pose


@dataclass
class TrackSummary:
    """What a tracking run did: counts, time, and the error against the frames' own poses.

    ``seconds`` is the wall time of the loop (locating and writing, not
    reading a recorded session beforehand); ``errors_mm`` holds, for every
    located frame that came with a pose, the distance between that pose and
    the estimate in floor metres (:func:`floor_pose`).
    """

    frames: int = 0
    located: int = 0
    tracked: int = 0
    widened: int = 0
    global_searches: int = 0
    fallbacks: int = 0
    confident: int = 0
    lost: int = 0
    seconds: float = 0.0
    stopped_by: str = "end"   # "end" of the input or "interrupt" (Ctrl-C)
    steps: list[Step] = field(default_factory=list, repr=False)
    stamps: list[int] = field(default_factory=list, repr=False)
    errors_mm: list[float] = field(default_factory=list, repr=False)

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else 0.0

    @property
    def median_error_mm(self) -> float | None:
        return float(np.median(self.errors_mm)) if self.errors_mm else None

    def median_locate_ms(self, mode: str) -> float | None:
        """Median time per frame of the frames answered by ``mode`` ("track", "wide" or "global")."""
        times = [s.seconds for s in self.steps if s.mode == mode]
        return float(np.median(times)) * 1e3 if times else None

    @property
    def median_track_radius_px(self) -> float | None:
        """Median half-size of the tracking window of the tracked frames (None if there were none)."""
        radii = [s.radius_px for s in self.steps if s.mode == TRACK]
        return float(np.median(radii)) if radii else None

    def to_dict(self) -> dict:
        def rounded(value, digits):
            return None if value is None else round(value, digits)

        return {"frames": self.frames, "located": self.located, "tracked": self.tracked, "widened": self.widened,
                "global_searches": self.global_searches, "fallbacks": self.fallbacks,
                "confident": self.confident, "lost": self.lost, "seconds": round(self.seconds, 3), "fps": round(self.fps, 1),
                "track_locate_ms": rounded(self.median_locate_ms(TRACK), 3),
                "track_radius_px": rounded(self.median_track_radius_px, 1),
                "wide_locate_ms": rounded(self.median_locate_ms(WIDE), 3),
                "global_locate_ms": rounded(self.median_locate_ms(GLOBAL), 3),
                "median_error_mm": rounded(self.median_error_mm, 3), "poses_with_truth": len(self.errors_mm),
                "stopped_by": self.stopped_by}

    def add(self, step: Step, error_mm: float | None, stamp_ns: int = 0) -> None:
        self.frames += 1
        self.located += step.estimate.located
        self.tracked += step.mode == TRACK
        self.widened += step.mode == WIDE
        self.global_searches += step.mode == GLOBAL
        self.fallbacks += step.fallback
        self.confident += bool(step.confident)
        self.lost += step.mode == LOST
        self.steps.append(step)
        self.stamps.append(int(stamp_ns))
        if error_mm is not None:
            self.errors_mm.append(error_mm)


def run_track(frames: Iterable[Frame], tracker: Tracker, *, writer: TrackWriter | None = None,
              total: int | None = None, progress: bool = True, searches=None) -> TrackSummary:
    """Track ``frames`` in order; write each answer with ``writer``; Ctrl-C ends the run cleanly.

    With ``searches`` (a started :class:`methods.tracking._pool.GlobalSearches`),
    up to its ``workers`` frames are read ahead, and those the tracker
    expects to search in the whole map (:meth:`Tracker.expects_global`) are
    located by the workers meanwhile; the steps are the same as without.
    Reading ahead waits for frames, so a live camera is tracked without.

    Parameters
    ----------
    frames : iterable of Frame
        A recorded session's frames, or :func:`source_frames` of a camera.
    tracker : Tracker or HypothesisTracker
    writer : TrackWriter, optional
        Where the poses go (a Ctrl-C never lands half-way through a frame's messages).
    total : int, optional
        Number of frames, for the progress bar.
    progress : bool
        Show a progress bar (stderr).
    searches : GlobalSearches, optional
        Worker processes for the whole-map searches.

    Returns
    -------
    TrackSummary
    """
    summary = TrackSummary()
    start = time.perf_counter()
    with tqdm(total=total, unit="frame", desc="tracking", file=sys.stderr, disable=not progress,
              dynamic_ncols=True) as bar, one_opencv_thread():
        try:
            for frame, searched in _read_ahead(frames, tracker, searches):
                step = tracker.step(frame.image, frame.stamp_ns, searched.result if searched else None)
                if writer is not None:
                    with interrupts_deferred():
                        writer.add(frame.stamp_ns, step, frame.image.shape[:2])
                summary.add(step, _error_mm(tracker.gmap, step.estimate, frame.pose), frame.stamp_ns)
                bar.update(1)
        except KeyboardInterrupt:
            summary.stopped_by = "interrupt"
    summary.seconds = time.perf_counter() - start
    return summary


def _read_ahead(frames: Iterable[Frame], tracker: Tracker, searches) -> Iterator[tuple[Frame, object]]:
    """``(frame, future or None)`` in order; with ``searches``, frames are read up to its ``workers``
    ahead of the one being answered, and those expected in the whole map are submitted to it."""
    source = iter(frames)
    if searches is None:
        yield from ((frame, None) for frame in source)
        return
    ahead: deque = deque()
    while True:
        while len(ahead) <= searches.workers and (frame := next(source, None)) is not None:
            expected = searches.ready and tracker.expects_global(len(ahead))
            ahead.append((frame, searches.submit(frame.image) if expected else None))
        if not ahead:
            return
        yield ahead.popleft()


def _error_mm(gmap: GroundMap, estimate: Estimate, truth: Pose | None) -> float | None:
    if truth is None or not estimate.located:
        return None
    pose = floor_pose(gmap, estimate)
    return math.hypot(pose.x_m - truth.x_m, pose.y_m - truth.y_m) * 1000.0


def source_frames(source: FrameSource) -> Iterator[Frame]:
    """The frames of a live (or any) source until it has no more, with strictly increasing stamps."""
    index, last = 0, -1
    while (capture := source.next_frame()) is not None:
        last = max(int(capture.stamp_ns), last + 1)
        yield Frame(index=index, stamp_ns=last, image=capture.image, pose=capture.pose)
        index += 1
