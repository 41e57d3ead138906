"""The query frames replayed as one path and tracked as ``groundmap track`` tracks a session: frames per second.

The queries are ordered along a serpentine through the survey's lanes and
given 30 Hz stamps; the path is tracked with a whole-map search worker per
core and in one process, which must give the same answers.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from ..._parallel import core_budget
from ...datasets._plan import plan_of
from ...datasets._session import Frame, Session
from ...errors import UserError
from ...methods.tracking._pool import GlobalSearches
from ...methods.tracking._run import TrackSummary, run_track
from ...methods.tracking._tracker import (
    DEFAULT_MIN_CONFIDENCE,
    DEFAULT_MIN_SCORE_RATIO,
    DEFAULT_RADIUS_PX,
    DEFAULT_WIDE_RADIUS_PX,
    Tracker,
)
from ...methods.tracking._writer import TrackWriter

#: Frame interval of the replayed path (30 Hz): only the constant-velocity prediction reads it.
REPLAY_INTERVAL_NS = 33_333_333
REPLAY_START_NS = 1_700_000_000_000_000_000


def serpentine_order(poses: np.ndarray, survey: Session) -> np.ndarray:
    """Query indices along a serpentine: lane by lane in x, down one lane and up the next.

    Lanes are the survey's columns and the midlines between them (half a
    column step apart); within a lane the path runs along +y, then −y in the
    next lane, as a robot driving the survey's columns would.
    """
    plan = plan_of(survey)
    half_step = plan.column_step_mm / 2000.0
    lanes = np.round((poses[:, 0] - plan.origin_x_m) / half_step).astype(int)
    order = []
    for rank, lane in enumerate(np.unique(lanes)):
        members = np.flatnonzero(lanes == lane)
        members = members[np.argsort(poses[members, 1], kind="stable")]
        order.extend(members if rank % 2 == 0 else members[::-1])
    return np.asarray(order, int)


def replay_frames(queries: Session, order: np.ndarray) -> list[Frame]:
    """The queries in ``order`` as one recording at 30 Hz (new stamps, the queries' true poses)."""
    return [Frame(index=k, stamp_ns=REPLAY_START_NS + k * REPLAY_INTERVAL_NS, image=queries.frames[i].image,
                  pose=queries.frames[i].pose) for k, i in enumerate(order)]


def track_throughput(method, gmap, survey: Session, queries: Session, *, radius_px: float = DEFAULT_RADIUS_PX,
                     wide_radius_px: float = DEFAULT_WIDE_RADIUS_PX,
                     min_confidence: float = DEFAULT_MIN_CONFIDENCE,
                     min_score_ratio: float = DEFAULT_MIN_SCORE_RATIO) -> dict:
    """Frames per second of ``groundmap track`` (locating and writing its MCAP) over the replayed path.

    Run as ``groundmap track --workers N`` runs a session, with a whole-map
    search worker per core of this process's budget (:class:`GlobalSearches`,
    timed once started: ``workers_start_s`` apart), and as its default does,
    in one process (``one_process``). Both runs must give the same answers.
    """
    poses = queries.poses_array()
    if np.isnan(poses[:, :2]).any():
        raise UserError("queries: every query needs a pose to be replayed as a path")
    frames = replay_frames(queries, serpentine_order(poses, survey))

    def run(searches=None) -> TrackSummary:
        tracker = Tracker(method, gmap, radius_px=radius_px, wide_radius_px=wide_radius_px,
                          min_confidence=min_confidence, min_score_ratio=min_score_ratio)
        with tempfile.TemporaryDirectory(prefix="groundmap-speed-") as folder:
            with TrackWriter(Path(folder) / "track.mcap", gmap) as writer:
                return run_track(frames, tracker, writer=writer, progress=False, searches=searches)

    alone = run()
    workers, start_s, summary = core_budget(), None, alone
    if workers > 1:
        start = time.perf_counter()
        with GlobalSearches(method, gmap, workers) as searches:
            searches.wait_started()
            start_s = time.perf_counter() - start
            summary = run(searches)
        if [s.estimate for s in summary.steps] != [s.estimate for s in alone.steps]:
            raise RuntimeError("groundmap track gave other answers with search workers than in one process")
    return {"method": method.name, "radius_px": radius_px, "wide_radius_px": wide_radius_px,
            "min_confidence": min_confidence, "min_score_ratio": min_score_ratio,
            "search_workers": workers if workers > 1 else 0, **summary.to_dict(),
            "workers_start_s": None if start_s is None else round(start_s, 2),
            "one_process": alone.to_dict() if workers > 1 else None}
