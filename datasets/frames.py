"""The coordinate frames of a robot with a downward camera, as static transforms for ``/tf_static``.

ROS tools place data by frame: REP 105's ``map`` and ``odom`` are metric and
z-up, so groundmap's pixel poses go on their own frame (``map_px``) and its
metric poses on ``floor``. :func:`camera_tf_chain` gives the chain
``floor → odom → base_link → camera`` for a track output: the floor frame is
where odometry starts (identity unless told), ``base_link`` the robot on the
floor (its moving pose is the pose topic itself; the static link is the
robot at the start), and the camera ``height_m`` above it looking straight
down, in the optical convention (z along the view, so rolled 180° about x
from a z-up ``base_link``).
"""

from __future__ import annotations

import math

from .session import Pose, yaw_to_quaternion

#: A 180° roll about x, (qx, qy, qz, qw): a z-up frame's optical camera looking straight down.
LOOKING_DOWN = (1.0, 0.0, 0.0, 0.0)


def camera_tf_chain(*, height_m: float = 0.33, odom_in_floor: Pose = Pose(0.0, 0.0, 0.0),
                    start: Pose = Pose(0.0, 0.0, 0.0), camera_yaw: float = 0.0,
                    floor_frame: str = "floor", odom_frame: str = "odom", base_frame: str = "base_link",
                    camera_frame: str = "camera") -> list[tuple[str, str, tuple, tuple]]:
    """The static transforms ``floor → odom → base_link → camera`` (parent, child, translation, rotation).

    Parameters
    ----------
    height_m : float
        Camera above the floor (the thesis's webcam: 0.33 m).
    odom_in_floor : Pose
        Where odometry's origin lies on the floor.
    start : Pose
        The robot in ``odom`` at the first frame.
    camera_yaw : float
        The camera's turn on its mount about the vertical (radians).
    """
    if not (math.isfinite(height_m) and height_m > 0):
        raise ValueError(f"camera height {height_m}: must be a positive number of metres")
    down = _times(yaw_to_quaternion(camera_yaw), LOOKING_DOWN)
    origin = (odom_in_floor.x_m, odom_in_floor.y_m, 0.0)
    return [(floor_frame, odom_frame, origin, yaw_to_quaternion(odom_in_floor.yaw)),
            (odom_frame, base_frame, (start.x_m, start.y_m, 0.0), yaw_to_quaternion(start.yaw)),
            (base_frame, camera_frame, (0.0, 0.0, float(height_m)), down)]


def _times(a: tuple, b: tuple) -> tuple:
    """Hamilton product of two ``(x, y, z, w)`` quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)
