"""A picture of a drive for people: the true path, where the camera fired, and the queries."""

from __future__ import annotations

import cv2
import numpy as np

from .._session import Pose, Session
from ._camera import Camera
from ._drives import Drive
from ._floors import Floor
from ._geometry import view_corners

_PATH = (255, 255, 255)
_FRAME = (230, 230, 230)
_ON_LANE = (60, 200, 60)
_BETWEEN = (0, 160, 255)
_OFFMAP = (40, 40, 230)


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
    return np.vstack([image, _legend(image.shape[1], floor, drive)])


def _legend(width: int, floor: Floor, drive: Drive) -> np.ndarray:
    lines = [(f"{floor.kind} floor, seed {floor.seed}: {drive.meta['path']} drive, {len(drive.frames)} frames, "
              f"odometry drift up to {drive.meta['odometry_drift_mm']:.0f} mm", _PATH),
             ("the camera's views", _FRAME), ("queries on a lane (or anywhere)", _ON_LANE),
             ("queries between lanes", _BETWEEN), ("off-map queries", _OFFMAP)]
    strip = np.full((24 * len(lines) + 12, width, 3), 32, np.uint8)
    for i, (text, colour) in enumerate(lines):
        cv2.putText(strip, text, (12, 26 + 24 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 1, cv2.LINE_AA)
    return strip
