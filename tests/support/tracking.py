"""A robust method, a planted loop and a drifting odometry for the tracker tests."""

from __future__ import annotations

import math

import pytest

from groundmap import methods
from groundmap.datasets._mcap_io import ODOMETRY_TOPIC, SessionWriter
from groundmap.datasets._session import Pose
from groundmap.methods.tracking._bank import crop_shape
from groundmap.methods.tracking._motion import relative_motion
from support.mcap import STEP, T0, PlantedFloor


def robust_method():
    """The default method's family with the located decision the tracker relies on, calibrated for
    the crop the tracker cuts from 120×160 frames."""
    return methods.get("i20_ratio", robust=True, yaw_search="phase", located_rule="threshold",
                       calibrate_shapes=(crop_shape(PlantedFloor.FRAME),), null_queries=100)


def drifting_odometry(poses: list[Pose], *, scale: float = 1.03, turn_per_m: float = 0.02,
                      frozen: int | None = None) -> list[tuple[int, Pose]]:
    """Odometry of a robot driving ``poses``: each step's length 3 % long and a slow turn, as worn
    wheels give; at frame ``frozen`` (a kidnap) the wheels do not turn at all."""
    x = y = yaw = 0.0
    out = [(T0, Pose(x, y, yaw))]
    for k in range(1, len(poses)):
        step = relative_motion(poses[k - 1], poses[k])
        if k != frozen:
            du, dv = step.du_m * scale, step.dv_m * scale
            x += math.cos(yaw) * du - math.sin(yaw) * dv
            y += math.sin(yaw) * du + math.cos(yaw) * dv
            yaw += step.dyaw + turn_per_m * step.distance_m
        out.append((T0 + k * STEP, Pose(x, y, yaw)))
    return out


def loop(n: int):
    """Centres (texture px) driving right, then down, 2 px a frame, inside the surveyed area."""
    path = [(110.5 + 2 * k, 100.5) for k in range(n // 2)]
    return path + [(path[-1][0], 100.5 + 2 * k) for k in range(1, n - len(path) + 1)]


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    """A map and a recorded drive: images, true poses on /robot/pose, drifting odometry on /odom."""
    folder = tmp_path_factory.mktemp("drive")
    floor = PlantedFloor(seed=3)
    robust_method().build_map(floor.survey).save(folder / "floor.gmap")
    frames = floor.path(loop(20))
    odometry = drifting_odometry([f.pose for f in frames])
    with SessionWriter(folder / "drive.mcap", role="queries", mm_per_px=floor.MM_PER_PX,
                       image_format="png") as writer:
        for frame, (stamp, pose) in zip(frames, odometry):
            writer.add_odometry(ODOMETRY_TOPIC, stamp, pose)
            writer.add(frame)
    return folder, frames
