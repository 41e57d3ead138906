"""A picture of a drive for people: the true path, where the camera fired, and the queries."""

from __future__ import annotations

import cv2
import numpy as np

from ..._pictures import GREEN, LIGHT_GREY, ORANGE, RED, WHITE, legend_strip
from .._session import Pose, Session
from ._camera import Camera
from ._drives import Drive
from ._floors import Floor
from ._geometry import view_corners

_PATH, _FRAME, _ON_LANE, _BETWEEN, _OFFMAP = WHITE, LIGHT_GREY, GREEN, ORANGE, RED


def drive_picture(floor: Floor, drive: Drive, camera: Camera, *, queries: Session | None = None,
                  offmap: Session | None = None, mm_per_px: float = 4.0) -> np.ndarray:
    """The floor at ``mm_per_px`` with the drive's true path (white), each frame's view (grey),
    queries (green on a lane or anywhere, orange between lanes) and off-map queries (red), and a
    legend strip below. Returns uint8 BGR."""
    factor = floor.mm_per_px / mm_per_px
    image = cv2.resize(floor.image, None, fx=factor, fy=factor, interpolation=cv2.INTER_AREA)

    def to_px(points_m: np.ndarray) -> np.ndarray:
        col, row = floor.to_pixel(points_m[..., 0], points_m[..., 1])
        return np.round(np.stack([col, row], axis=-1) * factor).astype(np.int32)

    for tick in drive.frames:
        cv2.polylines(image, [to_px(view_corners(camera, Pose(*map(float, drive.true_poses[tick]))))], True,
                      _FRAME, 1, cv2.LINE_AA)
    on_floor = drive.true_poses[~drive.lifted, :2]
    cv2.polylines(image, [to_px(on_floor)], False, _PATH, 2, cv2.LINE_AA)
    for session, colour in ((queries, None), (offmap, _OFFMAP)):
        if session is None:
            continue
        where = session.meta.get("where", [])
        for i, frame in enumerate(session.frames):
            dot = colour or (_BETWEEN if i < len(where) and where[i] == "between-lanes" else _ON_LANE)
            centre = to_px(np.array([frame.pose.x_m, frame.pose.y_m]))
            cv2.circle(image, (int(centre[0]), int(centre[1])), 4, dot, -1, cv2.LINE_AA)
    lines = [(f"{floor.kind} floor, seed {floor.seed}: {drive.meta['path']} drive, {len(drive.frames)} frames, "
              f"odometry drift up to {drive.meta['odometry_drift_mm']:.0f} mm", _PATH),
             ("the camera's views", _FRAME), ("queries on a lane (or anywhere)", _ON_LANE),
             ("queries between lanes", _BETWEEN), ("off-map queries", _OFFMAP)]
    return np.vstack([image, legend_strip(image.shape[1], lines)])
