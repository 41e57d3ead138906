"""A simulated drive recorded as a ROS 2 robot records it (REP 103 / 105).

The drives of :mod:`._drives` and :mod:`._tracking_drive` move the camera; the
robot here carries it on a mount (:data:`ROBOT_MOUNT`: 0.12 m ahead of
``base_link``, 0.3 m up; the drives move along the image's rows, so the
image's right faces the robot's front and its top the robot's left). Its bag holds what such a robot
publishes: ``nav_msgs/msg/Odometry`` of ``base_link`` in ``odom`` (z up, yaw
counter-clockwise) on ``/odom`` at the odometry's own rate, its ticks out of
step with the camera's; ``base_link → camera_optical_frame`` on
``/tf_static``; the pictures at the camera's rate, in frame
``camera_optical_frame``. The wheel odometry errs as the drive's does (a
scale error and a heading walk, :class:`._robot_motion.OdometryErrors`). The
``groundmap`` record says ``frames = rep103`` and keeps each picture's true
camera pose (``true_poses``, image floor) for the evaluation.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np

from .._atomic import atomic_path
from .._frames import (
    CAMERA_FRAME,
    FACING_FORWARD,
    ODOM_FRAME,
    READING_REP103,
    Mount,
    floor_to_base,
    floor_turn_to_map,
    mount_transforms,
    quaternion_product,
)
from .._mcap_io import IMAGE_TOPIC, ODOMETRY_TOPIC, Ros2Writer
from .._session import Pose, yaw_to_quaternion
from ._camera import Camera
from ._drive_sessions import _SURVEY_DAY, day_light, drive_frames, drive_meta
from ._drives import Drive
from ._lighting import LightingModel

#: A robot's downward camera 0.12 m ahead of ``base_link``, 0.3 m up, the image's right towards the front
#: (the simulated drives move along the image's column axis).
ROBOT_MOUNT = Mount((0.12, 0.0, 0.30), quaternion_product(yaw_to_quaternion(math.pi / 2), FACING_FORWARD),
                    "a robot's camera 0.12 m ahead of base_link")


def robot_ticks(drive: Drive, *, odometry_hz: float, camera_hz: float | None = None) -> tuple[np.ndarray, Drive]:
    """The odometry's ticks (every ``rate / odometry_hz`` from tick 0, and the last) and the drive with its
    pictures at ``camera_hz`` (every ``rate / camera_hz`` tick from tick 1, off the odometry's; None keeps the
    drive's own, e.g. a survey's distance-triggered ones). The drive's rate must be a multiple of both."""
    rate = 1e9 / float(np.median(np.diff(drive.stamps_ns)))
    every = int(round(rate / odometry_hz))
    ticks = np.arange(0, len(drive.stamps_ns), every)
    if ticks[-1] != len(drive.stamps_ns) - 1:
        ticks = np.append(ticks, len(drive.stamps_ns) - 1)
    if camera_hz is not None:
        frames = np.arange(1, len(drive.stamps_ns), int(round(rate / camera_hz)))
        drive = dataclasses.replace(drive, frames=frames[~drive.lifted[frames]])
    return ticks, drive


def write_robot_bag(drive: Drive, floor, path, *, role: str = "survey", camera: Camera = Camera(),
                    mount: Mount = ROBOT_MOUNT, odometry_hz: float = 20.0, camera_hz: float | None = None,
                    seed: int = 0, stream: int = _SURVEY_DAY, lighting: LightingModel = LightingModel(),
                    jpeg_quality: int = 90) -> pathlib.Path:
    """Render ``drive`` over ``floor`` and write it as a REP 103 robot's bag (see the module), atomically.

    Parameters
    ----------
    drive : Drive
        Its poses are the camera's (image floor); ``base_link`` follows by ``mount``.
    floor : Floor
    path : path-like
        Output ``.mcap``.
    role : {"survey", "queries"}
    camera, mount
        The camera and where it sits on the robot.
    odometry_hz, camera_hz
        As :func:`robot_ticks`.
    seed, stream, lighting, jpeg_quality
        As :func:`._drive_sessions.write_drive`.

    Returns
    -------
    pathlib.Path
    """
    ticks, drive = robot_ticks(drive, odometry_hz=odometry_hz, camera_hz=camera_hz)
    light = day_light(floor.extent_m(), seed=seed, stream=stream, lighting=lighting)
    pictures = drive_frames(drive, floor, camera=camera, light=light, rng=np.random.default_rng([seed, stream, 1]))
    meta = {**drive_meta(drive, floor, camera, seed, light), "frames": READING_REP103, "pose_source": "odometry",
            "odometry_hz": float(odometry_hz), "mount": [*mount.translation, *mount.rotation]}
    stamps = drive.stamps_ns
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        with Ros2Writer(tmp, role=role, mm_per_px=camera.mm_per_px, compression="none", jpeg_quality=jpeg_quality,
                        meta=meta) as writer:
            writer.add_static_transforms(int(stamps[0]), mount_transforms(mount))
            pending = next(pictures, None)
            for tick in [*ticks.tolist(), None]:
                while pending is not None and (tick is None or pending[0] < tick):
                    at, frame = pending
                    writer.add_image(IMAGE_TOPIC, int(stamps[at]), frame.image, frame_id=CAMERA_FRAME,
                                     what=f"frame {frame.index}")
                    pending = next(pictures, None)
                if tick is not None:
                    base = floor_to_base(Pose(*map(float, drive.odometry[tick])), mount)
                    writer.add_odometry(ODOMETRY_TOPIC, int(stamps[tick]), base, frame_id=ODOM_FRAME,
                                        speed_m_s=float(drive.twist[tick, 0]),
                                        yaw_rate=floor_turn_to_map(float(drive.twist[tick, 1])))
    return path
