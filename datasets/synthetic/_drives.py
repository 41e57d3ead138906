"""Robot drives as a robot drives them: true motion, wheel odometry, and when the camera fires.

A survey robot does not stop on the thesis's grid: it drives lanes at about
0.3 m/s, turns on the spot at their ends, and its camera fires every so many
millimetres of odometry (the overlap asked for). Its recorded pose is wheel
odometry, which drifts. Here the *true* motion is simulated tick by tick (a
pure-pursuit controller on a list of waypoints, the heading wandering by a
few degrees), and the odometry is integrated from the true motion with a
scale error and a heading random walk (:class:`OdometryErrors`; the
magnitudes and their reasons are in ``docs/synthetic-data.md``); the robot
itself is :mod:`._robot_motion`.

Three drives:

- :func:`serpentine_drive` — lanes along floor x, heading 0° and 180° on
  alternate lanes, frames at a chosen overlap;
- :func:`random_walk_drive` — random waypoints over the area: a path that
  crosses itself (loops), frames at any heading;
- :func:`._tracking_drive.tracking_drive` — a camera at 30 Hz, with a stop,
  a turn on the spot, a fast stretch, an excursion off the mapped area and
  one kidnap (lifted and put down elsewhere).

Rendering and writing them is :mod:`._drive_sessions`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ...errors import UserError
from ._camera import Camera
from ._geometry import Box, shrink
from ._robot_motion import Motion, OdometryErrors, Point, _Robot, integrate_odometry


@dataclass
class Drive:
    """A simulated drive: one row per odometry tick.

    Attributes
    ----------
    stamps_ns : ndarray, shape (T,)
    true_poses : ndarray, shape (T, 3)
        ``x, y, yaw`` (m, m, rad) of the camera centre; the pose before the
        lift while ``lifted``.
    odometry : ndarray, shape (T, 3)
        What the wheels report, in the floor frame (odometry starts at the
        true start pose).
    twist : ndarray, shape (T, 2)
        Measured forward speed (m/s) and yaw rate (rad/s).
    lifted : ndarray of bool, shape (T,)
        The robot is in the air (kidnap): no picture, the wheels measure nothing.
    frames : ndarray of int
        Ticks at which the camera took a picture.
    meta : dict
        ``path``, ``lanes`` (serpentine), ``events`` (tracking), the motion and
        odometry settings, ``odometry_drift_mm`` (largest over the frames).
    """

    stamps_ns: np.ndarray
    true_poses: np.ndarray
    odometry: np.ndarray
    twist: np.ndarray
    lifted: np.ndarray
    frames: np.ndarray
    meta: dict = field(default_factory=dict)

    def drift_mm(self) -> np.ndarray:
        """Distance (mm) between odometry and truth at every frame."""
        diff = self.odometry[self.frames, :2] - self.true_poses[self.frames, :2]
        return np.hypot(diff[:, 0], diff[:, 1]) * 1000.0

def _finish(robot: _Robot, frames: np.ndarray, errors: OdometryErrors, rng: np.random.Generator,
            first_stamp_ns: int, odometry: tuple | None, meta: dict) -> Drive:
    true = np.array(robot.poses)
    lifted = np.array(robot.lifted)
    odo, twist, scale_error = odometry or integrate_odometry(true, lifted, errors, rng, robot.dt)
    stamps = first_stamp_ns + np.round(np.arange(len(true)) * robot.dt * 1e9).astype(np.int64)
    drive = Drive(stamps, true, odo, twist, lifted, np.asarray(frames, int), dict(meta))
    drive.meta.update(motion=asdict(robot.motion), odometry=asdict(errors), odometry_scale_error=scale_error)
    drift = drive.drift_mm()
    drive.meta["odometry_drift_mm"] = float(drift.max()) if len(drift) else 0.0
    return drive


def _distance_frames(odometry: np.ndarray, ticks: np.ndarray, step_m: float) -> list[int]:
    """Ticks (of ``ticks``, in order) at which a camera firing every ``step_m`` of odometry fires."""
    out, travelled, last = [int(ticks[0])], 0.0, ticks[0]
    for i in ticks[1:]:
        travelled += math.hypot(*(odometry[i, :2] - odometry[last, :2]))
        last = i
        if travelled >= step_m - 1e-9:
            out.append(int(i))
            travelled = 0.0
    return out


def _check_overlap(overlap: float) -> None:
    if not 0.0 <= overlap < 1.0:
        raise UserError(f"overlap {overlap}: must be in [0, 1)")


def serpentine_lanes(area: Box, camera: Camera, lane_spacing_mm: float) -> list[dict]:
    """Lanes along floor x whose views cover ``area``: centre ``y_m``, ends ``x0_m``/``x1_m``, heading.

    Lane centres run from the area's top to its bottom at most
    ``lane_spacing_mm`` apart; odd lanes are driven back (heading 180°).
    """
    half_w, half_h = (d / 2000.0 for d in camera.footprint_mm)
    x0, y0, x1, y1 = shrink(area, half_w, half_h)
    if x1 < x0 or y1 < y0:
        raise UserError(f"area {area} m is smaller than one {camera.footprint_mm} mm view")
    if lane_spacing_mm <= 0 or lane_spacing_mm > camera.footprint_mm[1]:
        raise UserError(f"lane spacing {lane_spacing_mm} mm: must be > 0 and at most the view's "
                        f"{camera.footprint_mm[1]:g} mm height, or lanes leave gaps")
    count = int(math.ceil((y1 - y0) / (lane_spacing_mm / 1000.0) - 1e-9)) + 1
    ys = np.linspace(y0, y1, count) if count > 1 else np.array([y0])
    return [{"y_m": float(y), "x0_m": x0 if k % 2 == 0 else x1, "x1_m": x1 if k % 2 == 0 else x0,
             "heading_deg": 0.0 if k % 2 == 0 else 180.0} for k, y in enumerate(ys)]


def serpentine_drive(area: Box, *, camera: Camera = Camera(), overlap: float = 0.5,
                     lane_spacing_mm: float = 200.0, motion: Motion = Motion(),
                     errors: OdometryErrors = OdometryErrors(), seed: int = 0,
                     first_stamp_ns: int = 0) -> Drive:
    """Drive lanes along x to and fro, the camera firing at ``overlap`` along each lane.

    Parameters
    ----------
    area : (x_min, y_min, x_max, y_max)
        Floor (m) the views should cover.
    camera : Camera
    overlap : float
        Share of a view's width (along the lane) that successive frames
        share; the spacing is rounded so that a lane's first and last frames
        sit at its ends.
    lane_spacing_mm : float
        Largest distance between lane centres (at most the view's height).
    motion, errors, seed, first_stamp_ns
        How it drives, how its odometry errs, the seed, the first tick's stamp.

    Returns
    -------
    Drive
        ``meta["path"] = "serpentine"``, ``meta["lanes"]`` the lanes.
    """
    _check_overlap(overlap)
    rng = np.random.default_rng([seed, 11])
    lanes = serpentine_lanes(area, camera, lane_spacing_mm)
    first = lanes[0]
    robot = _Robot((first["x0_m"], first["y_m"], math.radians(first["heading_deg"])), motion, rng)
    for k, lane in enumerate(lanes):
        if k:
            robot.drive_to((lane["x0_m"], lane["y_m"]))
        robot.drive_to((lane["x1_m"], lane["y_m"]), segment=k)
    odometry = integrate_odometry(np.array(robot.poses), np.array(robot.lifted), errors, rng, robot.dt)
    segment = np.array(robot.segment)
    nominal_step = (1.0 - overlap) * camera.footprint_mm[0] / 1000.0
    frames = []
    for k, lane in enumerate(lanes):
        ticks = np.flatnonzero(segment == k)
        length = abs(lane["x1_m"] - lane["x0_m"])
        steps = max(1, int(math.ceil(length / nominal_step - 1e-9)))
        step = length / steps
        lane_frames = _distance_frames(odometry[0], ticks, step)
        # The camera also fires at the lane's end, where the robot stops to turn.
        to_end = math.hypot(*(odometry[0][ticks[-1], :2] - odometry[0][lane_frames[-1], :2]))
        if len(lane_frames) > 1 and to_end < step / 2:
            lane_frames[-1] = int(ticks[-1])
        elif lane_frames[-1] != ticks[-1]:
            lane_frames.append(int(ticks[-1]))
        frames += lane_frames
    return _finish(robot, np.array(frames), errors, rng, first_stamp_ns, odometry,
                   {"path": "serpentine", "lanes": lanes, "overlap": overlap,
                    "lane_spacing_mm": float(lane_spacing_mm)})


def _random_point(rng: np.random.Generator, box: Box, away_from: Point | None = None,
                  min_distance: float = 0.0) -> Point:
    for _ in range(1000):
        p = (float(rng.uniform(box[0], box[2])), float(rng.uniform(box[1], box[3])))
        if away_from is None or math.hypot(p[0] - away_from[0], p[1] - away_from[1]) >= min_distance:
            return p
    raise UserError(f"area {box} m has no point {min_distance} m from {away_from}")


def _inner_box(area: Box, camera: Camera, margin_m: float = 0.01) -> Box:
    """View centres whose views, at any heading, stay ``margin_m`` inside ``area``."""
    half_diagonal = math.hypot(*camera.footprint_mm) / 2000.0 + margin_m
    box = shrink(area, half_diagonal, half_diagonal)
    if box[0] >= box[2] or box[1] >= box[3]:
        raise UserError(f"area {area} m cannot hold a view at every heading; give a larger area")
    return box


def _hop_m(box: Box, wanted: float) -> float:
    """``wanted``, or less in a box too small to hold such hops from everywhere."""
    return min(wanted, 0.4 * max(box[2] - box[0], box[3] - box[1]))


def random_walk_drive(area: Box, *, camera: Camera = Camera(), length_m: float = 30.0, overlap: float = 0.5,
                      motion: Motion = Motion(), errors: OdometryErrors = OdometryErrors(), seed: int = 0,
                      first_stamp_ns: int = 0) -> Drive:
    """Drive between random waypoints until ``length_m`` is driven: a path that loops over itself.

    Views stay inside ``area`` at any heading. The camera fires every
    ``(1 − overlap)`` of a view's width of odometry distance, so frames come
    at every heading the path takes. Other parameters as for
    :func:`serpentine_drive`.

    Returns
    -------
    Drive
        ``meta["path"] = "random-walk"``, ``meta["waypoints"]``.
    """
    _check_overlap(overlap)
    rng = np.random.default_rng([seed, 12])
    inner = _inner_box(area, camera)
    start = _random_point(rng, inner)
    robot = _Robot((*start, float(rng.uniform(-math.pi, math.pi))), motion, rng)
    waypoints, driven = [start], 0.0
    while driven < length_m:
        target = _random_point(rng, inner, waypoints[-1], min_distance=_hop_m(inner, 0.3))
        driven += math.hypot(target[0] - waypoints[-1][0], target[1] - waypoints[-1][1])
        robot.drive_to(target, segment=0)
        waypoints.append(target)
    odometry = integrate_odometry(np.array(robot.poses), np.array(robot.lifted), errors, rng, robot.dt)
    ticks = np.flatnonzero(np.array(robot.segment) == 0)
    frames = _distance_frames(odometry[0], ticks, (1.0 - overlap) * camera.footprint_mm[0] / 1000.0)
    return _finish(robot, np.array(frames), errors, rng, first_stamp_ns, odometry,
                   {"path": "random-walk", "overlap": overlap, "waypoints": [list(p) for p in waypoints]})
