"""Record a survey: frames from a source, taken by a trigger, posed by a plan, into MCAP.

The operator drives the robot stop by stop, column by column, as the thesis
did (Section 4.1); the survey plan gives the nominal pose of each stop, which
is what odometry would report. A frame is taken on Enter at each stop, every
N seconds, or for every frame the source delivers. The file is written as
frames come (see :class:`datasets._mcap_io.SessionWriter`): a killed recorder
keeps what was flushed, and Ctrl-C finishes the file properly.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from tqdm import tqdm

from ..errors import UserError
from ._atomic import atomic_path, interrupts_deferred
from ._mcap_io import SessionWriter
from ._plan import SurveyPlan
from ._session import Frame
from ._sources import Capture, FrameSource

TRIGGERS = ("enter", "interval", "every-frame")


@dataclass(frozen=True)
class Trigger:
    """When to take a frame: ``enter`` (operator), ``interval`` (every ``every_s`` seconds), ``every-frame``."""

    kind: str = "enter"
    every_s: float = 1.0

    def __post_init__(self):
        if self.kind not in TRIGGERS:
            raise UserError(f"trigger {self.kind!r}: choose one of {', '.join(TRIGGERS)}")
        if self.kind == "interval" and not self.every_s > 0:
            raise UserError(f"--every {self.every_s}: must be a positive number of seconds")


@dataclass
class RecordResult:
    """What a recording did: frames written and whether Ctrl-C or the input ended it."""

    frames: int
    planned: int
    stopped_by: str  # "plan", "source", "input", "interrupt"


def _prompt(plan: SurveyPlan | None, k: int, planned: int) -> str:
    if plan is not None and k < len(plan):
        col, stop = plan.grid_position(k)
        pose = plan.nominal_pose(k)
        where = (f"column {col + 1}/{plan.columns}, stop {stop + 1}/{plan.stops} "
                 f"(x {pose.x_m:.3f} m, y {pose.y_m:.3f} m)")
    else:
        where = "beyond the plan (no nominal pose)"
    return f"{where}: press Enter to take frame {k + 1}/{planned}, Ctrl-C to finish"


def record(source: FrameSource, out: str | Path, *, plan: SurveyPlan | None, trigger: Trigger,
           role: str = "survey", mm_per_px: float, max_frames: int | None = None,
           image_format: str = "jpeg", jpeg_quality: int = 95, meta: dict | None = None,
           stdin: TextIO | None = None, stderr: TextIO | None = None, progress: bool = True) -> RecordResult:
    """Record frames from ``source`` into the MCAP file ``out``.

    Parameters
    ----------
    source : FrameSource
    out : path-like
        Written in place as frames come from a live source (so a crash keeps
        them), else whole or not at all (:func:`written_as_it_comes`).
    plan : SurveyPlan or None
        Frame ``k`` gets the plan's nominal pose of stop ``k`` unless the
        source knows the pose (an images CSV). None: the source gives every
        pose (posed images, a free path unless ``meta`` says ``grid``).
    trigger : Trigger
    role : {"survey", "queries"}
    mm_per_px : float
    max_frames : int, optional
        Stop after this many frames; default the plan's size (without a
        plan, the source's).
    image_format, jpeg_quality
        See :class:`datasets._mcap_io.SessionWriter`.
    meta : dict, optional
        Extra metadata (the plan and the source description are added).
    stdin, stderr : file, optional
        Where Enter is read and prompts go (default ``sys.stdin``/``sys.stderr``).
    progress : bool
        Show a progress bar of frames recorded/planned.

    Returns
    -------
    RecordResult
    """
    stdin = stdin or sys.stdin
    stderr = stderr or sys.stderr
    planned = int(max_frames) if max_frames else len(plan if plan is not None else source)
    if planned < 1:
        raise UserError(f"--frames {max_frames}: must be at least 1")
    meta = {**(meta or {}), "source": source.description}
    if plan is not None:
        meta["plan"] = plan.to_dict()
    # Slow triggers flush every frame: only the frame being written can be lost.
    flush_each = trigger.kind != "every-frame"
    stopped_by = "plan"
    with written_as_it_comes(out, source.live) as target, \
            SessionWriter(target, role=role, mm_per_px=mm_per_px, meta=meta, image_format=image_format,
                          jpeg_quality=jpeg_quality, fsync=source.live) as writer, \
            tqdm(total=planned, unit="frame", desc="recording", file=stderr, disable=not progress,
                 dynamic_ncols=True) as bar:
        last_taken: int | None = None
        last_stamp = -1
        try:
            while writer.frames_written < planned:
                k = writer.frames_written
                if trigger.kind == "enter":
                    bar.write(_prompt(plan, k, planned), file=stderr)
                    if stdin.readline() == "":
                        stopped_by = "input"
                        break
                capture = source.next_frame(fresh=trigger.kind == "enter")
                if capture is None:
                    stopped_by = "source"
                    break
                if trigger.kind == "interval" and last_taken is not None \
                        and capture.stamp_ns - last_taken < trigger.every_s * 1e9:
                    continue
                last_taken = capture.stamp_ns
                last_stamp = max(capture.stamp_ns, last_stamp + 1)
                frame = _frame(k, last_stamp, capture, plan)
                with interrupts_deferred():
                    writer.add(frame)
                    if flush_each:
                        writer.flush()
                bar.update(1)
        except KeyboardInterrupt:
            stopped_by = "interrupt"
    return RecordResult(writer.frames_written, planned, stopped_by)


def written_as_it_comes(out: str | Path, live: bool):
    """Where a recording writes: ``out`` itself for a live source (a killed recorder keeps every
    flushed frame of the operator's time), a temporary sibling renamed at the end otherwise (a file
    source can be read again, so a failed or concurrent recording never leaves half a file)."""
    return contextlib.nullcontext(Path(out)) if live else atomic_path(out)


def _frame(k: int, stamp_ns: int, capture: Capture, plan: SurveyPlan | None) -> Frame:
    pose = capture.pose
    if pose is None and plan is not None and k < len(plan):
        pose = plan.nominal_pose(k)
    return Frame(index=k, stamp_ns=stamp_ns, image=capture.image, pose=pose)
