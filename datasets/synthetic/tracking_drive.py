"""The tracking drive: a camera at 30 Hz on a robot that meets every event a tracker must survive.

A robot on its floor stops, turns on the spot, hurries (its pictures
smeared by the motion), wanders off the mapped area and back, and is now and
then picked up and put down elsewhere (a kidnap: its wheels see nothing).
:func:`tracking_drive` simulates one of each on the true motion of
:mod:`.drives`; rendering it is :mod:`.drive_sessions`.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from ..errors import UserError
from ..session import Pose
from .camera import Camera
from .drives import Drive, _finish, _hop_m, _inner_box, _random_point
from .geometry import Box, view_corners
from .robot_motion import Motion, OdometryErrors, Point, _Robot


def _outside_point(robot: _Robot, area: Box, beyond_m: float) -> Point:
    """The point ``beyond_m`` outside the area's edge nearest the robot, level with it."""
    x, y = robot.x, robot.y
    gaps = [(x - area[0], (area[0] - beyond_m, y)), (area[2] - x, (area[2] + beyond_m, y)),
            (y - area[1], (x, area[1] - beyond_m)), (area[3] - y, (x, area[3] + beyond_m))]
    return min(gaps)[1]


def _view_inside(camera: Camera, pose: np.ndarray, area: Box) -> bool:
    corners = view_corners(camera, Pose(*map(float, pose)))
    return bool((corners.min(axis=0) >= np.array(area[:2])).all() and (corners.max(axis=0) <= np.array(area[2:])).all())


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
                   offmap_beyond_m: float = 0.05) -> Drive:
    """A camera at ``rate_hz`` on a robot wandering the area, with one event of each kind a tracker meets.

    The drive is cut in six: wander, stop for ``stop_s``, wander, turn on
    the spot by ``turn_deg``, wander, drive ``fast_m`` at ``fast_m_s`` (its
    frames are smeared by the motion), wander, drive out over the nearest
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
        ``turn``, ``fast``, ``offmap`` and ``kidnap`` with their first and last
        frame numbers (``kidnap``: the first frame after the put-down, and
        where from/to); ``meta["off_map_frames"]`` the ``[first, last]`` spans
        of frames whose view is not wholly inside the area.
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

    def excursion() -> None:
        robot.drive_to(_outside_point(robot, area, offmap_beyond_m))
        robot.drive_to(_random_point(rng, inner, robot.anchor, min_distance=_hop_m(inner, 0.3)))

    sixth = duration_s / 6
    wander_until(sixth)
    mark("stop", lambda: robot.wait(stop_s))
    wander_until(2 * sixth)
    mark("turn", lambda: robot.turn_by(math.radians(turn_deg)), degrees=turn_deg)
    wander_until(3 * sixth)
    mark("fast", fast, speed_m_s=fast_m_s)
    wander_until(4 * sixth)
    if offmap_beyond_m > 0:
        mark("offmap", excursion)
    wander_until(5 * sixth)
    before = (robot.x, robot.y, robot.yaw)
    where = _random_point(rng, inner, (robot.x, robot.y), min_distance=_hop_m(inner, 1.0))
    after = (*where, float(rng.uniform(-math.pi, math.pi)))
    mark("kidnap", lambda: robot.lift_to(after, lift_s), origin=list(before), to=list(after))
    wander_until(max(duration_s, len(robot.poses) * robot.dt + sixth))   # a sixth after the kidnap, however late
    return _tracking_finish(robot, spans, area, camera, errors, rng, first_stamp_ns)


def _tracking_finish(robot: _Robot, spans: list, area: Box, camera: Camera, errors: OdometryErrors,
                     rng: np.random.Generator, first_stamp_ns: int) -> Drive:
    """The drive of :func:`tracking_drive`: its frames, events in frame numbers, off-map spans."""
    lifted = np.array(robot.lifted)
    frames = np.flatnonzero(~lifted)
    frame_of_tick = np.cumsum(~lifted) - 1
    events = []
    for kind, first_tick, last_tick, extra in spans:
        if kind == "kidnap":
            events.append({"kind": kind, "frame": int(frame_of_tick[last_tick]), **extra})
        else:
            events.append({"kind": kind, "first_frame": int(frame_of_tick[first_tick]),
                           "last_frame": int(frame_of_tick[last_tick]), **extra})
    true = np.array(robot.poses)
    outside = np.array([not _view_inside(camera, true[t], area) for t in frames])
    return _finish(robot, frames, errors, rng, first_stamp_ns, None,
                   {"path": "tracking", "events": events, "off_map_frames": _frame_spans(outside)})
