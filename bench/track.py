"""Follow a sequence of frames through a map, searching near the last answer (issue 6).

A robot that knows where it was a frame ago need not search the whole map:
:class:`Tracker` asks the method to search a window of ``radius_px`` around
the previous estimate (moved on by the last velocity when ``predict``), and
falls back to a whole-map search when the windowed answer is not to be
trusted — no place claimed, a confidence below ``min_confidence``, or a best
match on the window's edge (then the true place most likely lies outside it).

:func:`run_track` drives a tracker over frames and, with a
:class:`TrackWriter`, writes what Foxglove and ROS 2 tools show: the pose in
floor metres on :data:`POSE_TOPIC`, the pose in map pixels on
:data:`POSE_PX_TOPIC`, the map's gray mosaic once on :data:`MAP_TOPIC` and,
for Foxglove's Image panel, the camera footprint and trail drawn over that
mosaic on :data:`ANNOTATIONS_TOPIC`.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from datasets import ros_messages
from datasets.errors import UserError
from datasets.mcap_io import Ros2Writer
from datasets.recorder import interrupts_deferred
from datasets.session import Frame, Pose
from datasets.sources import FrameSource
from methods import Estimate, GroundMap, Method

DEFAULT_RADIUS_PX = 48.0
#: Suits the default method on the default dataset: windows holding the true place gave
#: confidences above 0.14 (5th percentile), windows missing it below 0.06 (95th percentile).
DEFAULT_MIN_CONFIDENCE = 0.1
#: An answer this close (px) to the window's edge is taken for a match that lies beyond it.
EDGE_PX = 1.0

POSE_TOPIC = "/groundmap/pose"
POSE_PX_TOPIC = "/groundmap/pose_px"
MAP_TOPIC = "/groundmap/map"
ANNOTATIONS_TOPIC = "/groundmap/annotations"
FLOOR_FRAME_ID = "floor"
MAP_FRAME_ID = "map"
#: How many past positions the drawn trail keeps.
TRAIL_LENGTH = 300

TRACK, GLOBAL = "track", "global"


@dataclass(frozen=True)
class Step:
    """What the tracker did for one frame.

    Attributes
    ----------
    estimate : Estimate
        The answer used (the windowed one, or the global one after a fallback).
    mode : {"track", "global"}
        Which search gave ``estimate``.
    fallback : bool
        A windowed search was tried and rejected before the global one.
    prior : (float, float) or None
        Centre of the window searched first, map pixels.
    seconds : float
        Time spent in ``locate`` for this frame.
    """

    estimate: Estimate
    mode: str
    fallback: bool
    prior: tuple[float, float] | None
    seconds: float


class Tracker:
    """Locate frame after frame, each near the last answer, with a global search to fall back on.

    Parameters
    ----------
    method : Method
        The method that built ``gmap``.
    gmap : GroundMap
    radius_px : float
        Half-size of the search window around the prior, map pixels.
    min_confidence : float
        A windowed answer below this confidence triggers a global search.
    predict : bool
        Move the prior on by the last velocity (map px per ns of stamp) when
        the two previous frames were both located.
    """

    def __init__(self, method: Method, gmap: GroundMap, *, radius_px: float = DEFAULT_RADIUS_PX,
                 min_confidence: float = DEFAULT_MIN_CONFIDENCE, predict: bool = True):
        if not (math.isfinite(radius_px) and radius_px >= 2 * EDGE_PX):
            raise UserError(f"--radius-px {radius_px}: need a search radius of at least {2 * EDGE_PX:g} px")
        if not (math.isfinite(min_confidence) and 0.0 <= min_confidence <= 1.0):
            raise UserError(f"--min-confidence {min_confidence}: need a number in [0, 1]")
        method.check_map(gmap)
        self.method, self.gmap = method, gmap
        self.radius_px, self.min_confidence, self.predict = float(radius_px), float(min_confidence), predict
        self._history: deque[tuple[int, float, float]] = deque(maxlen=2)   # (stamp_ns, x_px, y_px)

    def prior(self, stamp_ns: int) -> tuple[float, float] | None:
        """Where to search first for a frame stamped ``stamp_ns``; None means the whole map."""
        if not self._history:
            return None
        t1, x1, y1 = self._history[-1]
        if self.predict and len(self._history) == 2:
            t0, x0, y0 = self._history[0]
            if t1 > t0:
                ahead = (stamp_ns - t1) / (t1 - t0)
                return x1 + (x1 - x0) * ahead, y1 + (y1 - y0) * ahead
        return x1, y1

    def trusted(self, estimate: Estimate, prior: tuple[float, float]) -> bool:
        """Whether a windowed answer stands: located, confident, and not on the window's edge.

        Where the map's border clips the window the answer may lie on that
        border; it is then inside ``radius_px − EDGE_PX`` of the prior and stands.
        """
        if not estimate.located or estimate.confidence < self.min_confidence:
            return False
        reach = max(abs(estimate.x_px - prior[0]), abs(estimate.y_px - prior[1]))
        return reach < self.radius_px - EDGE_PX

    def step(self, image: np.ndarray, stamp_ns: int) -> Step:
        """Locate one frame: in the window around the prior, else (or without a prior) in the whole map."""
        start = time.perf_counter()
        prior = self.prior(stamp_ns)
        estimate, mode = None, GLOBAL
        if prior is not None:
            windowed = self.method.locate(self.gmap, image, near=prior, radius_px=self.radius_px)
            if self.trusted(windowed, prior):
                estimate, mode = windowed, TRACK
        if estimate is None:
            estimate = self.method.locate(self.gmap, image)
            self._history.clear()   # a jump: the last velocity no longer holds
        if estimate.located:
            self._history.append((int(stamp_ns), estimate.x_px, estimate.y_px))
        else:
            self._history.clear()
        return Step(estimate, mode, prior is not None and mode == GLOBAL, prior, time.perf_counter() - start)


def floor_pose(gmap: GroundMap, estimate: Estimate) -> Pose:
    """The estimate in floor metres: position through ``gmap.to_floor``, yaw plus the map's rotation."""
    m = gmap.floor_transform()
    x_m, y_m = gmap.to_floor(estimate.x_px, estimate.y_px)
    return Pose(x_m, y_m, estimate.yaw + math.atan2(m[1, 0], m[0, 0]))


class TrackWriter(Ros2Writer):
    """The MCAP file of ``groundmap track``: poses in floor metres and map pixels, the map, a drawing.

    Parameters
    ----------
    path : path-like
        Output ``.mcap`` file, written as frames come (a crash keeps what was flushed).
    gmap : GroundMap
        The map tracked in; its gray mosaic is written once (PNG), stamped
        like the first frame so that a player starts there.
    meta : dict, optional
        More of the ``groundmap`` metadata record (role ``track``).
    """

    def __init__(self, path, gmap: GroundMap, *, meta: dict | None = None):
        gmap.floor_transform()   # a map without floor poses fails here, before the file is begun
        super().__init__(path, role="track", mm_per_px=gmap.mm_per_px,
                         meta={"method": gmap.method, **(meta or {})}, image_format="png")
        self.gmap = gmap
        self.poses_written = 0
        self._map_written = False
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_LENGTH)
        self._Annotations = self.message_type(ros_messages.IMAGE_ANNOTATIONS)
        types = self._codec.message_type
        self._Circle = types("foxglove_msgs/msg/CircleAnnotation") if False else None  # noqa: set below
        self._types = {name: self._codec_type(name) for name in
                       ("Time", "Point2", "Color", "CircleAnnotation", "PointsAnnotation", "TextAnnotation")}

    def _codec_type(self, short: str):
        package = "builtin_interfaces" if short == "Time" else "foxglove_msgs"
        return self._codec._store.types[f"{package}/msg/{short}"]
