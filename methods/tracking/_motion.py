"""How far the camera moved between two frames: from the robot's odometry, or from the frames themselves.

The tracker predicts each hypothesis by the camera's motion since the last
frame, expressed in the camera's own axes (u right, v down, yaw about the
floor normal) so that it moves every hypothesis the same way whatever its
place on the map. Two sources give it:

- :class:`OdometryMotion`: the session's odometry (``nav_msgs/Odometry`` or
  ``PoseStamped`` in the robot's odometry frame), interpolated at the frame
  stamps; its drift is bounded per frame by the noise model of
  :class:`MotionNoise`.
- :class:`VisualMotion`: without odometry, the shift of the picture between
  consecutive frames (phase correlation, :func:`cv2.phaseCorrelate`); it
  measures no turn, so the turn rate of the last two map fixes is carried on,
  with a larger noise.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import cv2
import numpy as np

from ...datasets._session import Pose


@dataclass(frozen=True)
class Motion:
    """The camera's motion between two frames, in its own axes of the earlier frame.

    Attributes
    ----------
    du_m, dv_m : float
        Displacement of the image centre along the image's u (right) and v
        (down) axes, metres.
    dyaw : float
        Turn, radians (positive turns u towards v).
    measured_yaw : bool
        False when the source cannot measure the turn (the visual shift):
        the tracker then carries the last turn rate on.
    """

    du_m: float = 0.0
    dv_m: float = 0.0
    dyaw: float = 0.0
    measured_yaw: bool = True

    @property
    def distance_m(self) -> float:
        return math.hypot(self.du_m, self.dv_m)


@dataclass(frozen=True)
class MotionNoise:
    """Standard deviations the prediction adds per frame, from how wheel odometry goes wrong.

    A wheel odometer errs in proportion to the path: tyre wear and load change
    the wheel radius by about a percent, slip on a smooth floor adds as much,
    and a turn on the spot scrubs the wheels sideways (a few percent of the
    angle). Doubled here, since an underestimated noise shrinks the window
    below the true error. The floors are those of a room: a frame-to-frame
    error of a few millimetres at most.

    Attributes
    ----------
    per_metre : float
        Translation error per metre travelled (0.04 = 4 %).
    floor_m : float
        Translation error per frame even when standing (vibration, stamp jitter).
    per_radian : float
        Turn error per radian turned.
    yaw_per_metre : float
        Turn error (rad) per metre travelled (unequal wheel radii).
    yaw_floor : float
        Turn error per frame even when standing, radians.
    """

    per_metre: float = 0.04
    floor_m: float = 0.0003
    per_radian: float = 0.04
    yaw_per_metre: float = 0.02
    yaw_floor: float = 0.0015

    def variances(self, motion: Motion) -> tuple[float, float]:
        """Variance of the translation per axis (m²) and of the turn (rad²) that ``motion`` adds."""
        d = motion.distance_m
        sigma_t = self.per_metre * d + self.floor_m
        sigma_r = self.per_radian * abs(motion.dyaw) + self.yaw_per_metre * d + self.yaw_floor
        return sigma_t ** 2, sigma_r ** 2


#: Without odometry: the picture's shift is good to about a pixel, but the turn is a guess.
VISUAL_NOISE = MotionNoise(per_metre=0.05, floor_m=0.0015, per_radian=0.3, yaw_per_metre=0.05, yaw_floor=0.01)


def relative_motion(before: Pose, after: Pose) -> Motion:
    """The motion from ``before`` to ``after`` (two poses of one frame, e.g. odometry) in ``before``'s axes."""
    dx, dy = after.x_m - before.x_m, after.y_m - before.y_m
    c, s = math.cos(before.yaw), math.sin(before.yaw)
    turn = math.remainder(after.yaw - before.yaw, math.tau)
    return Motion(c * dx + s * dy, -s * dx + c * dy, turn)


class OdometryMotion:
    """Motion between frames from odometry poses, interpolated at the frame stamps.

    Parameters
    ----------
    poses : list of (int, Pose)
        ``(stamp_ns, pose)`` of the odometry (any frame: only differences count).
    """

    noise = MotionNoise()

    def __init__(self, poses: list[tuple[int, Pose]]):
        ordered = sorted(poses, key=lambda sp: sp[0])
        if len(ordered) < 2:
            raise ValueError("odometry needs at least two poses")
        self._stamps = [s for s, _ in ordered]
        self._poses = [p for _, p in ordered]
        self._last: Pose | None = None

    def pose_at(self, stamp_ns: int) -> Pose:
        """The odometry pose at ``stamp_ns`` (linear between neighbours, held beyond the ends)."""
        i = bisect.bisect_left(self._stamps, stamp_ns)
        if i <= 0:
            return self._poses[0]
        if i >= len(self._stamps):
            return self._poses[-1]
        t0, t1 = self._stamps[i - 1], self._stamps[i]
        a, b = self._poses[i - 1], self._poses[i]
        f = (stamp_ns - t0) / (t1 - t0) if t1 > t0 else 1.0
        turn = math.remainder(b.yaw - a.yaw, math.tau)
        return Pose(a.x_m + f * (b.x_m - a.x_m), a.y_m + f * (b.y_m - a.y_m), a.yaw + f * turn)

    def step(self, stamp_ns: int, image: np.ndarray) -> Motion | None:
        """The motion since the previous call (None on the first)."""
        pose = self.pose_at(stamp_ns)
        last, self._last = self._last, pose
        return None if last is None else relative_motion(last, pose)


class VisualMotion:
    """Motion between frames from the frames themselves: the phase-correlation shift of the picture.

    Parameters
    ----------
    mm_per_px : float
        Scale of the frames.
    """

    noise = VISUAL_NOISE

    def __init__(self, mm_per_px: float):
        self.mm_per_px = float(mm_per_px)
        self._last: np.ndarray | None = None
        self._window: np.ndarray | None = None

    def step(self, stamp_ns: int, image: np.ndarray) -> Motion | None:
        """The picture's shift since the previous frame as a camera motion (None on the first).

        The floor moves through the picture opposite to the camera: content
        shifted by (+du, +dv) pixels means the camera moved by (−du, −dv).
        Half-size pictures keep the cost at a fraction of a millisecond.
        """
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        small = cv2.resize(gray, (gray.shape[1] // 2, gray.shape[0] // 2), interpolation=cv2.INTER_AREA)
        small = small.astype(np.float32)
        if self._window is None or self._window.shape != small.shape:
            self._window = cv2.createHanningWindow(small.shape[::-1], cv2.CV_32F)
        last, self._last = self._last, small
        if last is None or last.shape != small.shape:
            return None
        (du, dv), _ = cv2.phaseCorrelate(last, small, self._window)
        scale = 2.0 * self.mm_per_px / 1000.0
        return Motion(-du * scale, -dv * scale, 0.0, measured_yaw=False)
