"""Follow a sequence of frames through a map, searching near the last answer (issue 6).

A robot that knows where it was a frame ago need not search the whole map.
:class:`Tracker` predicts where the frame lies (the last estimate moved on by
the last velocity when ``predict``) and searches, in this order,

1. a *tracking window* around the prediction, sized from the motion: twice
   the largest recent prediction error plus a margin, at most ``radius_px``
   (when the motion asks more, straight to 3),
2. a *wide window* of ``wide_radius_px``, searched coarse-to-fine, for a
   jump out of the tracking window,
3. the whole map,

and takes the first answer to be trusted: a place claimed, a confidence of
at least ``min_confidence``, not on the window's edge (the true place most
likely lies beyond it), and a score of at least ``min_score_ratio`` times the
previous answer's. The last test matters because a window that misses the
true place still has a best peak, and among a few thousand placements that
peak can stand out from the next one (a fair confidence) while scoring far
below a true match.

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
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from groundmap.datasets import ros_messages
from groundmap.datasets.errors import UserError
from groundmap.datasets.mcap_io import Ros2Writer
from groundmap.datasets.recorder import interrupts_deferred
from groundmap.datasets.session import Frame, Pose
from groundmap.datasets.sources import FrameSource
from groundmap.methods import Estimate, GroundMap, Method
from groundmap.methods.core.scores import one_opencv_thread

#: The largest tracking window (half-size, map px); larger motion goes to the wide window.
DEFAULT_RADIUS_PX = 48.0
#: The wide window: 320 mm at 1.25 mm/px, several frames of a fast robot or a few dropped frames.
DEFAULT_WIDE_RADIUS_PX = 256.0
#: The tracking window is this many times the largest recent prediction error (the error of a
#: constant-velocity prediction can double from one frame to the next: a robot brakes or turns)...
MOTION_GROWTH = 2.0
#: ... plus this margin (px): sub-pixel jitter, and room for the answer off the window's edge.
MOTION_MARGIN_PX = 4.0
#: The smallest tracking window (half-size, px).
MIN_RADIUS_PX = 8.0
#: How many recent prediction errors size the tracking window.
MOTION_MEMORY = 4
#: Suits the default method on the default dataset: windows holding the true place gave
#: confidences above 0.14 (5th percentile), windows missing it below 0.06 (95th percentile).
DEFAULT_MIN_CONFIDENCE = 0.1
#: A windowed answer scoring below this share of the previous answer's score is a miss: on the
#: default dataset true matches of the default method score ~0.95, the best of a window
#: missing the true place ~0.55 (0.70 at the 95th percentile).
DEFAULT_MIN_SCORE_RATIO = 0.8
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

TRACK, WIDE, GLOBAL = "track", "wide", "global"
#: Footprint colour (RGBA) per mode: green tracked, yellow found in the wide window, orange global.
MODE_COLOURS = {TRACK: (0.1, 0.9, 0.2, 1.0), WIDE: (1.0, 0.9, 0.1, 1.0), GLOBAL: (1.0, 0.6, 0.0, 1.0)}


@dataclass(frozen=True)
class Step:
    """What the tracker did for one frame.

    Attributes
    ----------
    estimate : Estimate
        The answer used.
    mode : {"track", "wide", "global"}
        Which search gave ``estimate``: the tracking window, the wide window
        or the whole map.
    fallback : bool
        A window was searched and its answer rejected before this one.
    prior : (float, float) or None
        The predicted place (centre of the windows), map pixels.
    seconds : float
        Time spent in ``locate`` for this frame.
    radius_px : float or None
        Half-size of the first window searched (None: the whole map first).
    """

    estimate: Estimate
    mode: str
    fallback: bool
    prior: tuple[float, float] | None
    seconds: float
    radius_px: float | None = None


class Tracker:
    """Locate frame after frame near a prediction, widening the search only when it must.

    Parameters
    ----------
    method : Method
        The method that built ``gmap``.
    gmap : GroundMap
    radius_px : float
        Largest half-size of the tracking window, map pixels. The window is
        sized from the motion (:meth:`window_radius`); until two frames have
        been located in a row it is this size.
    min_confidence : float
        A windowed answer below this confidence is rejected.
    min_score_ratio : float
        So is a windowed answer scoring below this share of the previous
        answer's score.
    predict : bool
        Move the prior on by the last velocity (map px per ns of stamp) when
        the two previous frames were both located.
    wide_radius_px : float
        Half-size of the wide window searched when the tracking window's
        answer is rejected; 0 goes straight to the whole map.
    """

    def __init__(self, method: Method, gmap: GroundMap, *, radius_px: float = DEFAULT_RADIUS_PX,
                 min_confidence: float = DEFAULT_MIN_CONFIDENCE,
                 min_score_ratio: float = DEFAULT_MIN_SCORE_RATIO, predict: bool = True,
                 wide_radius_px: float = DEFAULT_WIDE_RADIUS_PX):
        if not (math.isfinite(radius_px) and radius_px >= 2 * EDGE_PX):
            raise UserError(f"--radius-px {radius_px}: need a search radius of at least {2 * EDGE_PX:g} px")
        if not (math.isfinite(wide_radius_px) and (wide_radius_px == 0 or wide_radius_px > radius_px)):
            raise UserError(f"--wide-radius-px {wide_radius_px}: need 0 (no wide window) or more than "
                            f"--radius-px ({radius_px:g})")
        for option, value in (("--min-confidence", min_confidence), ("--min-score-ratio", min_score_ratio)):
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise UserError(f"{option} {value}: need a number in [0, 1]")
        method.check_map(gmap)
        self.method, self.gmap = method, gmap
        self.radius_px, self.wide_radius_px, self.predict = float(radius_px), float(wide_radius_px), predict
        self.min_confidence, self.min_score_ratio = float(min_confidence), float(min_score_ratio)
        self._history: deque[tuple[int, float, float]] = deque(maxlen=2)   # (stamp_ns, x_px, y_px)
        self._errors: deque[float] = deque(maxlen=MOTION_MEMORY)           # recent prediction errors, px
        self._last_score: float | None = None
        self._modelled = False   # the last prior came from the model that predicts the next one

    def prior(self, stamp_ns: int) -> tuple[float, float] | None:
        """Where to search first for a frame stamped ``stamp_ns``; None means the whole map."""
        self._modelled = not self.predict
        if not self._history:
            return None
        t1, x1, y1 = self._history[-1]
        if self.predict and len(self._history) == 2:
            t0, x0, y0 = self._history[0]
            if t1 > t0:
                self._modelled = True
                ahead = (stamp_ns - t1) / (t1 - t0)
                return x1 + (x1 - x0) * ahead, y1 + (y1 - y0) * ahead
        return x1, y1

    @staticmethod
    def radius_for(error_px: float) -> float:
        """The tracking window for a largest recent prediction error (px): growth × error + margin."""
        return max(MIN_RADIUS_PX, MOTION_GROWTH * float(error_px) + MOTION_MARGIN_PX)

    def window_radius(self) -> float:
        """Half-size the motion asks of the tracking window: :meth:`radius_for` the largest of the
        last :data:`MOTION_MEMORY` prediction errors, or ``radius_px`` while the motion is unknown.
        More than ``radius_px`` means the tracking window is skipped.

        Only errors of the prediction in use count: with ``predict``, those of
        constant-velocity priors (a frame predicted without a velocity, just
        after a global search, measures the motion, not the prediction).
        """
        return self.radius_for(max(self._errors)) if self._errors else self.radius_px

    def trusted(self, estimate: Estimate, prior: tuple[float, float], radius_px: float | None = None) -> bool:
        """Whether a windowed answer stands: located, confident, scoring like the last, not on the edge.

        Where the map's border clips the window the answer may lie on that
        border; it is then inside ``radius_px − EDGE_PX`` of the prior and
        stands. ``radius_px`` is the window's (default: the largest tracking window).
        """
        radius = self.radius_px if radius_px is None else radius_px
        if not estimate.located or estimate.confidence < self.min_confidence:
            return False
        if self._last_score is not None and estimate.score < self.min_score_ratio * self._last_score:
            return False
        reach = max(abs(estimate.x_px - prior[0]), abs(estimate.y_px - prior[1]))
        return reach < radius - EDGE_PX

    def windows(self) -> list[tuple[str, float]]:
        """The windows to try before the whole map, ``(mode, radius_px)`` in order.

        While the motion is predictable (:meth:`window_radius` within
        ``radius_px``): the tracking window, then the wide window for a
        sudden jump. Otherwise none: when recent frames jumped by more than a
        tracking window holds, a window wide enough costs about what the
        whole map does (the reduced-map stage of the search is a small part
        of it) and would often need the whole-map search after it anyway.
        """
        need = self.window_radius()
        if need > self.radius_px:
            return []
        return [(TRACK, need)] + ([(WIDE, self.wide_radius_px)] if self.wide_radius_px > 0 else [])

    def expects_global(self, ahead: int) -> bool:
        """Whether the frame after ``ahead`` frames not yet answered will be searched in the whole map.

        Its tracking window is skipped (:meth:`windows`) when the largest
        prediction error still remembered by then asks for more than
        ``radius_px``; each frame before it adds at most one error, so the
        last ``MOTION_MEMORY − ahead`` errors known now are still remembered.
        Certain for ``ahead`` ≤ 1; further ahead a frame in between that is
        not located clears the memory, and :meth:`step` then drops the
        whole-map answer it was given.
        """
        keep = MOTION_MEMORY - ahead
        recent = list(self._errors)[-keep:] if keep > 0 else []
        return bool(recent) and self.radius_for(max(recent)) > self.radius_px

    def step(self, image: np.ndarray, stamp_ns: int,
             searched: Callable[[], tuple[Estimate, float]] | None = None) -> Step:
        """Locate one frame: in the windows around the prediction, else (or without one) in the whole map.

        ``searched()`` gives the frame's whole-map answer and the seconds it
        took, found ahead (:mod:`methods.tracking.pool`; it may wait for it). It
        stands in for the whole-map search only where one is made, so the
        steps are the same without it.
        """
        start = time.perf_counter()
        prior = self.prior(stamp_ns)
        estimate, mode, tried = None, GLOBAL, False
        windows = self.windows() if prior is not None else []
        for name, radius in windows:
            windowed = self.method.locate(self.gmap, image, near=prior, radius_px=radius)
            if self.trusted(windowed, prior, radius):
                estimate, mode = windowed, name
                break
            tried = True
        if estimate is None and searched is not None:
            estimate, searched_s = searched()   # found ahead: the step took the search's time, not the wait's
            start = time.perf_counter() - searched_s
        elif estimate is None:
            # The velocity stays: after a jump it is wrong for one frame (one more wide search),
            # but fast motion that outran the window is caught on the next frame.
            estimate = self.method.locate(self.gmap, image)
        if estimate.located:
            if prior is not None and self._modelled:
                self._errors.append(max(abs(estimate.x_px - prior[0]), abs(estimate.y_px - prior[1])))
            self._history.append((int(stamp_ns), estimate.x_px, estimate.y_px))
            self._last_score = estimate.score
        else:
            self._history.clear()
            self._errors.clear()
            self._last_score = None
        return Step(estimate, mode, tried, prior, time.perf_counter() - start,
                    windows[0][1] if windows else None)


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
        # encoded now (a 2000×2000 PNG takes ~0.1 s), written with the first frame's stamp
        self._map_png = self.encode_image(gmap.gray, "png", what="map mosaic")
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_LENGTH)
        self._trail_points: deque = deque(maxlen=TRAIL_LENGTH)   # the same as Point2 messages, made once

    def add(self, stamp_ns: int, step: Step, image_size: tuple[int, int]) -> None:
        """Write one frame's answer, stamped like the frame (the map first, once).

        A located answer gives a pose on :data:`POSE_TOPIC` and
        :data:`POSE_PX_TOPIC`; every frame gets a drawing on
        :data:`ANNOTATIONS_TOPIC` (the footprint only when located).
        """
        if not self._map_written:
            self.write_map(stamp_ns)
        estimate = step.estimate
        if estimate.located:
            self.add_pose(POSE_TOPIC, stamp_ns, floor_pose(self.gmap, estimate), frame_id=FLOOR_FRAME_ID)
            self.add_pose(POSE_PX_TOPIC, stamp_ns, Pose(estimate.x_px, estimate.y_px, estimate.yaw),
                          frame_id=MAP_FRAME_ID)
            self._trail.append((estimate.x_px, estimate.y_px))
            self._trail_points.append(self._point(estimate.x_px, estimate.y_px))
            self.poses_written += 1
        self.add_message(ANNOTATIONS_TOPIC, ros_messages.IMAGE_ANNOTATIONS, stamp_ns,
                         self._drawing(stamp_ns, step, image_size))

    def write_map(self, stamp_ns: int) -> None:
        """Write the map's gray mosaic on :data:`MAP_TOPIC` (done by the first :meth:`add`)."""
        self.add_encoded_image(MAP_TOPIC, stamp_ns, "png", self._map_png, frame_id=MAP_FRAME_ID)
        self._map_written = True

    def close(self) -> None:
        if not self._closed and not self._map_written:
            self.write_map(0)   # no frame came: the file still shows the map
        super().close()

    def _point(self, x_px: float, y_px: float):
        """A map position as a Foxglove ``Point2``: annotation pixels start at the top-left corner of
        pixel (0, 0), map pixels at its centre."""
        return self.message_type("foxglove_msgs/msg/Point2")(x=float(x_px) + 0.5, y=float(y_px) + 0.5)

    def _drawing(self, stamp_ns: int, step: Step, image_size: tuple[int, int]):
        """Foxglove ``ImageAnnotations`` over the map: footprint, centre, trail and a label."""
        t = self.message_type
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        stamp = t("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)
        Color = t("foxglove_msgs/msg/Color")
        Points = t("foxglove_msgs/msg/PointsAnnotation")
        point = self._point

        def lines(kind: int, points, rgba):
            return Points(timestamp=stamp, type=kind, points=points, outline_color=Color(*rgba),
                          outline_colors=[], fill_color=Color(0.0, 0.0, 0.0, 0.0), thickness=3.0)

        estimate = step.estimate
        colour = MODE_COLOURS[step.mode]
        shapes = [lines(ros_messages.LINE_STRIP, list(self._trail_points), (0.2, 0.5, 1.0, 0.8))]
        circles, label = [], f"{step.mode} {estimate.confidence:.2f}"
        if estimate.located:
            corners = footprint(estimate, image_size)
            shapes.append(lines(ros_messages.LINE_LOOP, [point(x, y) for x, y in corners], colour))
            circles.append(t("foxglove_msgs/msg/CircleAnnotation")(
                timestamp=stamp, position=point(estimate.x_px, estimate.y_px), diameter=12.0, thickness=3.0,
                fill_color=Color(*colour), outline_color=Color(*colour)))
            where = point(*corners[0])
        else:
            label = "not located"
            where = point(*(self._trail[-1] if self._trail else (0.0, 0.0)))
        text = t("foxglove_msgs/msg/TextAnnotation")(
            timestamp=stamp, position=where, text=label, font_size=28.0,
            text_color=Color(1.0, 1.0, 1.0, 1.0), background_color=Color(0.0, 0.0, 0.0, 0.6))
        return t(ros_messages.IMAGE_ANNOTATIONS)(circles=circles, points=shapes, texts=[text])


def footprint(estimate: Estimate, image_size: tuple[int, int]) -> list[tuple[float, float]]:
    """Map-pixel corners of the located image (top-left, top-right, bottom-right, bottom-left)."""
    height, width = image_size
    c, s = math.cos(estimate.yaw), math.sin(estimate.yaw)
    corners = [(-width / 2, -height / 2), (width / 2, -height / 2), (width / 2, height / 2),
               (-width / 2, height / 2)]
    return [(estimate.x_px + c * u - s * v, estimate.y_px + s * u + c * v) for u, v in corners]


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
    seconds: float = 0.0
    stopped_by: str = "end"   # "end" of the input or "interrupt" (Ctrl-C)
    steps: list[Step] = field(default_factory=list, repr=False)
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
                "seconds": round(self.seconds, 3), "fps": round(self.fps, 1),
                "track_locate_ms": rounded(self.median_locate_ms(TRACK), 3),
                "track_radius_px": rounded(self.median_track_radius_px, 1),
                "wide_locate_ms": rounded(self.median_locate_ms(WIDE), 3),
                "global_locate_ms": rounded(self.median_locate_ms(GLOBAL), 3),
                "median_error_mm": rounded(self.median_error_mm, 3), "poses_with_truth": len(self.errors_mm),
                "stopped_by": self.stopped_by}

    def add(self, step: Step, error_mm: float | None) -> None:
        self.frames += 1
        self.located += step.estimate.located
        self.tracked += step.mode == TRACK
        self.widened += step.mode == WIDE
        self.global_searches += step.mode == GLOBAL
        self.fallbacks += step.fallback
        self.steps.append(step)
        if error_mm is not None:
            self.errors_mm.append(error_mm)


def run_track(frames: Iterable[Frame], tracker: Tracker, *, writer: TrackWriter | None = None,
              total: int | None = None, progress: bool = True, searches=None) -> TrackSummary:
    """Track ``frames`` in order; write each answer with ``writer``; Ctrl-C ends the run cleanly.

    With ``searches`` (a started :class:`methods.tracking.pool.GlobalSearches`),
    up to its ``workers`` frames are read ahead, and those the tracker
    expects to search in the whole map (:meth:`Tracker.expects_global`) are
    located by the workers meanwhile; the steps are the same as without.
    Reading ahead waits for frames, so a live camera is tracked without.

    Parameters
    ----------
    frames : iterable of Frame
        A recorded session's frames, or :func:`source_frames` of a camera.
    tracker : Tracker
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
                summary.add(step, _error_mm(tracker.gmap, step.estimate, frame.pose))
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
