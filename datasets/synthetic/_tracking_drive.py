"""The tracking drive: a camera at 30 Hz on a robot that meets every event a tracker must survive.

A robot on its floor stops, turns on the spot, hurries (its pictures
smeared by the motion), wanders off the mapped area and back, and is now and
then picked up and put down elsewhere (a kidnap: its wheels see nothing).
:func:`tracking_drive` simulates one of each on the true motion of
:mod:`._drives`; rendering it is :mod:`._drive_sessions`.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from ...errors import UserError
from .._session import Pose
from ._camera import Camera
from ._drives import Drive, _finish, _hop_m, _inner_box, _random_point
from ._geometry import Box, view_corners
from ._robot_motion import Motion, OdometryErrors, Point, _Robot


def _outside_point(robot: _Robot, area: Box, beyond_m: float) -> Point:
    """The point ``beyond_m`` outside the area's edge nearest the robot, level with it."""
    x, y = robot.x, robot.y
    gaps = [(x - area[0], (area[0] - beyond_m, y)), (area[2] - x, (area[2] + beyond_m, y)),
            (y - area[1], (x, area[1] - beyond_m)), (area[3] - y, (x, area[3] + beyond_m))]
    return min(gaps)[1]


def _view_inside(camera: Camera, pose: np.ndarray, area: Box) -> bool:
    corners = view_corners(camera, Pose(*map(float, pose)))
    return bool((corners.min(axis=0) >= np.array(area[:2])).all() and (corners.max(axis=0) <= np.array(area[2:])).all())


#: Share of the view past the area's edge on the edge run.
EDGE_SHARE = 0.3
#: A view on the edge run lies up to this much more past the edge than asked: the heading wanders a few
#: degrees and the turn onto the run sweeps the view's long side across the edge.
EDGE_WANDER = 0.08
#: Points a side of the grid over a view that measures its share past the area's edge (1/300 resolution).
_SHARE_GRID = (20, 15)


def view_share_outside(camera: Camera, pose: np.ndarray, area: Box) -> float:
    """Share of a view's area that lies outside ``area`` (sampled on a :data:`_SHARE_GRID` grid)."""
    corners = view_corners(camera, Pose(*map(float, pose)))
    a = (np.arange(_SHARE_GRID[0]) + 0.5) / _SHARE_GRID[0]
    b = (np.arange(_SHARE_GRID[1]) + 0.5) / _SHARE_GRID[1]
    u, v = np.meshgrid(a, b)
    points = (corners[0] + u[..., None] * (corners[1] - corners[0]) + v[..., None] * (corners[3] - corners[0]))
    inside = ((points[..., 0] >= area[0]) & (points[..., 0] <= area[2]) & (points[..., 1] >= area[1])
              & (points[..., 1] <= area[3]))
    return float(1.0 - inside.mean())


def _edge_run(robot: _Robot, area: Box, camera: Camera, share: float, length_m: float) -> tuple[Point, Point]:
    """Start and end of a run along the area's edge nearest the robot whose view, heading along the
    edge, lies ``share`` past it; the run keeps a view's length from the corners."""
    inset = (0.5 - share) * camera.footprint_mm[1] / 1000.0   # the view's height lies across its heading
    margin = camera.footprint_mm[0] / 1000.0
    x, y = robot.x, robot.y
    gaps = [(x - area[0], 0, area[0] + inset), (area[2] - x, 0, area[2] - inset),
            (y - area[1], 1, area[1] + inset), (area[3] - y, 1, area[3] - inset)]
    _, axis, level = min(gaps)
    lo, hi = (area[1], area[3]) if axis == 0 else (area[0], area[2])
    lo, hi = lo + margin, max(lo + margin, hi - margin)
    at = min(max(y if axis == 0 else x, lo), hi)
    end = min(at + length_m, hi) if hi - at >= at - lo else max(at - length_m, lo)
    return ((level, at), (level, end)) if axis == 0 else ((at, level), (end, level))


def _frame_spans(mask: np.ndarray) -> list[list[int]]:
    """``[first, last]`` index spans where ``mask`` holds."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return [[int(a), int(b) - 1] for a, b in zip(edges[::2], edges[1::2])]


def shortest_duration_s(*, stop_s: float = 3.0, lift_s: float = 2.0) -> float:
    """The shortest tracking drive that holds its stop and its kidnap with room to wander between them."""
    return 4 * (stop_s + lift_s)


def tracking_drive(area: Box, *, camera: Camera = Camera(), duration_s: float = 130.0, rate_hz: float = 30.0,
                   motion: Motion = Motion(), errors: OdometryErrors = OdometryErrors(), seed: int = 0,
                   first_stamp_ns: int = 0, stop_s: float = 3.0, turn_deg: float = 360.0,
                   lift_s: float = 2.0, fast_m_s: float = 0.5, fast_m: float = 1.0,
                   edge_share: float = EDGE_SHARE, edge_m: float = 1.2, offmap_beyond_m: float = 0.05) -> Drive:
    """A camera at ``rate_hz`` on a robot wandering the area, with one event of each kind a tracker meets.

    The drive is cut in seven: wander, stop for ``stop_s``, wander, turn on
    the spot by ``turn_deg``, wander, drive ``fast_m`` at ``fast_m_s`` (its
    frames are smeared by the motion), wander, drive ``edge_m`` along the
    nearest edge of the area with ``edge_share`` of the view past it (4 s at
    0.3 m/s; ``edge_m`` 0: none), wander, drive out over the nearest
    edge of the area until the view's centre is ``offmap_beyond_m`` beyond
    it and back (``offmap_beyond_m`` 0: no excursion), wander, lifted for
    ``lift_s`` and put down at least 1 m away at a random heading (odometry
    does not see it), wander until ``duration_s`` (and at least a sixth of it
    after the put-down, when the events ran late). Every tick on the floor
    is a frame. (In an area too small for that, waypoints and the put-down
    are as far apart as it allows.)

    Returns
    -------
    Drive
        ``meta["path"] = "tracking"``; ``meta["events"]`` lists ``stop``,
        ``turn``, ``fast``, ``edge``, ``offmap`` and ``kidnap`` with their first
        and last frame numbers (``kidnap``: the first frame after the put-down,
        and where from/to; ``edge``: the largest share of a view past the
        edge, ``max_share``); ``meta["off_map_frames"]`` the ``[first, last]``
        spans of frames whose view is not wholly inside the area, and
        ``meta["beyond_edge_frames"]`` those with more than ``edge_share`` +
        :data:`EDGE_WANDER` of it outside.
    """
    if duration_s < shortest_duration_s(stop_s=stop_s, lift_s=lift_s):
        raise UserError(f"tracking drive of {duration_s} s: too short for its stop and kidnap; give at least "
                        f"{shortest_duration_s(stop_s=stop_s, lift_s=lift_s):g} s")
    motion = Motion(**{**asdict(motion), "rate_hz": rate_hz})
    rng = np.random.default_rng([seed, 13])
    inner = _inner_box(area, camera)
    start = _random_point(rng, inner)
    robot = _Robot((*start, float(rng.uniform(-math.pi, math.pi))), motion, rng)
    spans = []

    def wander_until(seconds: float) -> None:
        while len(robot.poses) * robot.dt < seconds:
            robot.drive_to(_random_point(rng, inner, robot.anchor, min_distance=_hop_m(inner, 0.3)))

    def mark(kind: str, action, **extra) -> None:
        first_tick = len(robot.poses)
        action()
        spans.append((kind, first_tick, len(robot.poses) - 1, extra))

    def fast() -> None:
        target = _random_point(rng, inner, robot.anchor, min_distance=_hop_m(inner, fast_m))
        robot.drive_to(target, speed_m_s=fast_m_s)

    def along_edge() -> None:
        start, end = _edge_run(robot, area, camera, edge_share, edge_m)
        robot.drive_to(start)
        robot.drive_to(end)
        robot.drive_to(_random_point(rng, inner, robot.anchor, min_distance=_hop_m(inner, 0.3)))

    def excursion() -> None:
        robot.drive_to(_outside_point(robot, area, offmap_beyond_m))
        robot.drive_to(_random_point(rng, inner, robot.anchor, min_distance=_hop_m(inner, 0.3)))

    seventh = duration_s / 7
    wander_until(seventh)
    mark("stop", lambda: robot.wait(stop_s))
    wander_until(2 * seventh)
    mark("turn", lambda: robot.turn_by(math.radians(turn_deg)), degrees=turn_deg)
    wander_until(3 * seventh)
    mark("fast", fast, speed_m_s=fast_m_s)
    wander_until(4 * seventh)
    if edge_m > 0:
        mark("edge", along_edge, share=edge_share)
    wander_until(5 * seventh)
    if offmap_beyond_m > 0:
        mark("offmap", excursion)
    wander_until(6 * seventh)
    before = (robot.x, robot.y, robot.yaw)
    where = _random_point(rng, inner, (robot.x, robot.y), min_distance=_hop_m(inner, 1.0))
    after = (*where, float(rng.uniform(-math.pi, math.pi)))
    mark("kidnap", lambda: robot.lift_to(after, lift_s), origin=list(before), to=list(after))
    wander_until(max(duration_s, len(robot.poses) * robot.dt + seventh))   # a seventh after the kidnap, however late
    return _tracking_finish(robot, spans, area, camera, errors, rng, first_stamp_ns, edge_share)


def _tracking_finish(robot: _Robot, spans: list, area: Box, camera: Camera, errors: OdometryErrors,
                     rng: np.random.Generator, first_stamp_ns: int, edge_share: float) -> Drive:
    """The drive of :func:`tracking_drive`: its frames, events in frame numbers, off-map spans."""
    lifted = np.array(robot.lifted)
    frames = np.flatnonzero(~lifted)
    frame_of_tick = np.cumsum(~lifted) - 1
    true = np.array(robot.poses)
    shares = np.array([view_share_outside(camera, true[t], area) for t in frames])
    events = []
    for kind, first_tick, last_tick, extra in spans:
        if kind == "edge":
            extra = {**extra, "max_share": round(float(shares[frame_of_tick[first_tick]:
                                                               frame_of_tick[last_tick] + 1].max()), 3)}
        if kind == "kidnap":
            events.append({"kind": kind, "frame": int(frame_of_tick[last_tick]), **extra})
        else:
            events.append({"kind": kind, "first_frame": int(frame_of_tick[first_tick]),
                           "last_frame": int(frame_of_tick[last_tick]), **extra})
    outside = np.array([not _view_inside(camera, true[t], area) for t in frames])
    return _finish(robot, frames, errors, rng, first_stamp_ns, None,
                   {"path": "tracking", "events": events, "off_map_frames": _frame_spans(outside),
                    "beyond_edge_frames": _frame_spans(shares > edge_share + EDGE_WANDER)})
