"""A picture of the floor truth for people: the survey grid and where the queries were taken."""

from __future__ import annotations

import cv2
import numpy as np

from ..._pictures import GREEN, LIGHT_GREY, ORANGE, RED, WHITE, legend_strip
from .._plan import SurveyPlan
from .._session import Session
from ._camera import Camera
from ._floors import Floor
from ._geometry import survey_footprint

_FOOTPRINT, _GRID, _WITHIN, _BETWEEN, _OFFMAP = WHITE, LIGHT_GREY, GREEN, ORANGE, RED


def floor_picture(floor: Floor, plan: SurveyPlan, camera: Camera, *, queries: Session | None = None,
                  offmap: Session | None = None, mm_per_px: float = 4.0) -> np.ndarray:
    """The floor at ``mm_per_px`` with the survey's stop cells and the query positions drawn.

    White: the survey footprint; light grey: each stop's cell (column step ×
    stop step around its nominal pose); green / orange dots: queries within /
    between columns; red dots: off-map queries; a legend strip below.
    Returns uint8 BGR.
    """
    factor = floor.mm_per_px / mm_per_px
    image = cv2.resize(floor.image, None, fx=factor, fy=factor, interpolation=cv2.INTER_AREA)

    def to_px(x_m, y_m):
        col, row = floor.to_pixel(x_m, y_m)
        return int(round(float(col) * factor)), int(round(float(row) * factor))

    half_col, half_stop = plan.column_step_mm / 2000.0, plan.stop_step_mm / 2000.0
    for k in range(len(plan)):
        pose = plan.nominal_pose(k)
        cv2.rectangle(image, to_px(pose.x_m - half_col, pose.y_m - half_stop),
                      to_px(pose.x_m + half_col, pose.y_m + half_stop), _GRID, 1, cv2.LINE_AA)
    x0, y0, x1, y1 = survey_footprint(plan, camera)
    cv2.rectangle(image, to_px(x0, y0), to_px(x1, y1), _FOOTPRINT, 2, cv2.LINE_AA)
    if queries is not None:
        within = int(queries.meta.get("within", len(queries)))
        for i, frame in enumerate(queries.frames):
            cv2.circle(image, to_px(frame.pose.x_m, frame.pose.y_m), 4, _WITHIN if i < within else _BETWEEN,
                       -1, cv2.LINE_AA)
    if offmap is not None:
        for frame in offmap.frames:
            cv2.circle(image, to_px(frame.pose.x_m, frame.pose.y_m), 4, _OFFMAP, -1, cv2.LINE_AA)
    lines = [(f"{floor.kind} floor, seed {floor.seed}, {floor.width_mm / 1000:.2f} x "
              f"{floor.height_mm / 1000:.2f} m", _FOOTPRINT),
             ("survey footprint and stop cells", _GRID), ("queries within columns", _WITHIN),
             ("queries between columns", _BETWEEN), ("off-map queries", _OFFMAP)]
    return np.vstack([image, legend_strip(image.shape[1], lines)])
