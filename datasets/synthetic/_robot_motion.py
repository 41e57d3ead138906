"""The simulated survey robot: its true motion tick by tick and the wheel odometry it records.

The true motion is a pure-pursuit controller on a list of waypoints, the
heading wandering by a few degrees; the odometry is integrated from it with a
scale error and a heading random walk (:class:`OdometryErrors`; magnitudes and
reasons in ``docs/synthetic-data.md``). The drives that steer it are
:mod:`._drives` and :mod:`._tracking_drive`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import UserError

Point = tuple[float, float]

#: A bearing error beyond this makes the robot turn on the spot before driving on.
TURN_ON_SPOT_DEG = 20.0
#: The controller steers towards a point this far ahead on the segment (pure pursuit).
LOOKAHEAD_M = 0.3


@dataclass(frozen=True)
class OdometryErrors:
    """How wheel odometry differs from the true motion.

    Attributes
    ----------
    scale_error_pct : float
        Every distance is measured this much too long or too short (the sign
        is drawn per drive): the wheel radius the robot assumes is off.
    heading_walk_deg_per_sqrt_m : float
        Random walk of the measured heading: its standard deviation grows
        by this per square root of metre of wheel travel (slip, the tyres'
        contact points wandering across their width).
    wheel_base_m : float
        Distance between the wheels: turning on the spot by dθ makes each
        wheel travel ``wheel_base_m / 2 · |dθ|``, which walks the heading too.
    """

    scale_error_pct: float = 1.0
    heading_walk_deg_per_sqrt_m: float = 0.2
    wheel_base_m: float = 0.25

    def __post_init__(self):
        if self.scale_error_pct < 0 or self.heading_walk_deg_per_sqrt_m < 0 or self.wheel_base_m <= 0:
            raise UserError("odometry errors: scale_error_pct and heading_walk_deg_per_sqrt_m must be >= 0 "
                            "and wheel_base_m > 0")


@dataclass(frozen=True)
class Motion:
    """How the robot moves.

    Attributes
    ----------
    speed_m_s : float
        Forward speed on straights.
    turn_rate_deg_s : float
        Rate of a turn on the spot.
    wander_deg : float
        Standard deviation of the heading's wander about the commanded
        course (uneven floor, motor mismatch, the controller's own play).
    wander_time_s : float
        Correlation time of the wander (an Ornstein–Uhlenbeck process).
    rate_hz : float
        Simulation and odometry rate; a frame is always taken at a tick.
    """

    speed_m_s: float = 0.3
    turn_rate_deg_s: float = 90.0
    wander_deg: float = 2.0
    wander_time_s: float = 1.0
    rate_hz: float = 50.0

    def __post_init__(self):
        if self.speed_m_s <= 0 or self.turn_rate_deg_s <= 0 or self.rate_hz <= 0 or self.wander_time_s <= 0:
            raise UserError("motion: speed, turn rate, rate and wander time must be > 0")
        if self.wander_deg < 0:
            raise UserError("motion: wander_deg must be >= 0")


def _wrap(angle):
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


class _Robot:
    """Tick-by-tick true motion of a differential-drive robot following waypoints."""

    def __init__(self, start: tuple[float, float, float], motion: Motion, rng: np.random.Generator):
        self.motion, self.rng = motion, rng
        self.dt = 1.0 / motion.rate_hz
        self.x, self.y, self.yaw = start
        self.anchor = (self.x, self.y)
        self.wander = float(rng.normal(0.0, math.radians(motion.wander_deg)))
        self.poses: list[tuple[float, float, float]] = [start]
        self.lifted: list[bool] = [False]
        self.segment: list[int] = [-1]          # which survey segment a tick is on (-1: none)

    def _tick(self, *, segment: int = -1, lifted: bool = False) -> None:
        self.poses.append((self.x, self.y, self.yaw))
        self.lifted.append(lifted)
        self.segment.append(segment)

    def _step_wander(self) -> None:
        tau, sigma = self.motion.wander_time_s, math.radians(self.motion.wander_deg)
        a = math.exp(-self.dt / tau)
        self.wander = a * self.wander + sigma * math.sqrt(1 - a * a) * float(self.rng.standard_normal())

    def turn_to(self, heading: float) -> None:
        """Turn on the spot to ``heading`` at the turn rate."""
        step = math.radians(self.motion.turn_rate_deg_s) * self.dt
        remaining = float(_wrap(heading - self.yaw))
        while abs(remaining) > step:
            self.yaw = float(_wrap(self.yaw + math.copysign(step, remaining)))
            remaining = float(_wrap(heading - self.yaw))
            self._tick()
        self.yaw = float(_wrap(heading))
        self._tick()

    def turn_by(self, angle: float) -> None:
        """Turn on the spot by ``angle`` (radians, may exceed a full turn)."""
        step = math.radians(self.motion.turn_rate_deg_s) * self.dt
        for _ in range(int(abs(angle) // step)):
            self.yaw = float(_wrap(self.yaw + math.copysign(step, angle)))
            self._tick()

    def wait(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.dt))):
            self._tick()

    def lift_to(self, pose: tuple[float, float, float], seconds: float) -> None:
        """Lift the robot for ``seconds`` and put it down at ``pose`` (a kidnap)."""
        for _ in range(max(1, int(round(seconds / self.dt)))):
            self._tick(lifted=True)
        self.x, self.y, self.yaw = pose
        self.anchor = (self.x, self.y)
        self._tick()

    def drive_to(self, target: Point, *, segment: int = -1, speed_m_s: float | None = None) -> None:
        """Drive from the last waypoint to ``target`` by pure pursuit, the heading wandering (at
        ``speed_m_s``, default the motion's speed)."""
        ax, ay = self.anchor
        length = math.hypot(target[0] - ax, target[1] - ay)
        self.anchor = target
        if length < 1e-9:
            return
        dx, dy = (target[0] - ax) / length, (target[1] - ay) / length

        def course() -> float:
            along = (self.x - ax) * dx + (self.y - ay) * dy
            cx, cy = ax + dx * (along + LOOKAHEAD_M), ay + dy * (along + LOOKAHEAD_M)
            return math.atan2(cy - self.y, cx - self.x) + self.wander

        if abs(float(_wrap(course() - self.yaw))) > math.radians(TURN_ON_SPOT_DEG):
            self.turn_to(course())
        step = (speed_m_s or self.motion.speed_m_s) * self.dt
        while (self.x - ax) * dx + (self.y - ay) * dy < length - 1e-9:
            self._step_wander()
            turned = float(_wrap(course() - self.yaw))
            mid = self.yaw + turned / 2          # an arc, to second order: along the mean heading
            left = length - ((self.x - ax) * dx + (self.y - ay) * dy)
            move = min(step, left / max(math.cos(mid - math.atan2(dy, dx)), 0.5))
            self.x += move * math.cos(mid)
            self.y += move * math.sin(mid)
            self.yaw = float(_wrap(self.yaw + turned))
            self._tick(segment=segment)


def integrate_odometry(true_poses: np.ndarray, lifted: np.ndarray, errors: OdometryErrors,
                       rng: np.random.Generator, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Wheel odometry of a true motion: per tick the measured distance and turn, integrated.

    Parameters
    ----------
    true_poses : ndarray, shape (T, 3)
    lifted : ndarray of bool, shape (T,)
        A step from or to a lifted tick measures nothing.
    errors : OdometryErrors
    rng : numpy.random.Generator
        Draws the sign of the scale error and the heading walk.
    dt : float
        Seconds per tick (for the twist).

    Returns
    -------
    odometry : ndarray, shape (T, 3)
    twist : ndarray, shape (T, 2)
    scale_error : float
        The drawn relative scale error (e.g. +0.01).
    """
    scale_error = float(rng.choice([-1.0, 1.0])) * errors.scale_error_pct / 100.0
    walk = math.radians(errors.heading_walk_deg_per_sqrt_m)
    n = len(true_poses)
    odometry, twist = np.empty((n, 3)), np.zeros((n, 2))
    odometry[0] = true_poses[0]
    noise = rng.standard_normal(n)
    for i in range(1, n):
        odometry[i] = odometry[i - 1]
        if lifted[i] or lifted[i - 1]:
            continue
        x0, y0, t0 = true_poses[i - 1]
        x1, y1, t1 = true_poses[i]
        turn = float(_wrap(t1 - t0))
        mid = t0 + turn / 2
        distance = (x1 - x0) * math.cos(mid) + (y1 - y0) * math.sin(mid)
        wheel_travel = abs(distance) + errors.wheel_base_m / 2 * abs(turn)
        measured_distance = distance * (1.0 + scale_error)
        measured_turn = turn + walk * math.sqrt(wheel_travel) * noise[i]
        heading = odometry[i - 1, 2] + measured_turn / 2
        odometry[i, 0] += measured_distance * math.cos(heading)
        odometry[i, 1] += measured_distance * math.sin(heading)
        odometry[i, 2] = float(_wrap(odometry[i - 1, 2] + measured_turn))
        twist[i] = measured_distance / dt, measured_turn / dt
    return odometry, twist, scale_error
