"""Where views lie: the survey's footprint, a view's corners, the floor that holds it all.

Boxes are ``(x_min, y_min, x_max, y_max)`` in floor metres. A view's
footprint spans ``W × H`` pixels of ``mm_per_px · scale`` around its centre
(pixel edges, not centres, so that neighbouring frames tile exactly).
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import UserError
from .._plan import SurveyPlan
from .._session import Pose
from ._camera import Camera

Box = tuple[float, float, float, float]


def survey_footprint(plan: SurveyPlan, camera: Camera) -> Box:
    """The floor covered by the survey's nominal views."""
    half_w, half_h = (d / 2000.0 for d in camera.footprint_mm)
    last_x = plan.origin_x_m + (plan.columns - 1) * plan.column_step_mm / 1000.0
    last_y = plan.origin_y_m + (plan.stops - 1) * plan.stop_step_mm / 1000.0
    return plan.origin_x_m - half_w, plan.origin_y_m - half_h, last_x + half_w, last_y + half_h


def view_half_extent(camera: Camera, yaw: float, scale: float = 1.0) -> tuple[float, float]:
    """Half width and half height (m) of the axis-aligned box around a turned view."""
    half_w, half_h = (d * scale / 2000.0 for d in camera.footprint_mm)
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    return c * half_w + s * half_h, s * half_w + c * half_h


def view_corners(camera: Camera, pose: Pose, scale: float = 1.0) -> np.ndarray:
    """(4, 2) floor positions (m) of a view's corners."""
    half_w, half_h = (d * scale / 2000.0 for d in camera.footprint_mm)
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    local = np.array([(-half_w, -half_h), (half_w, -half_h), (half_w, half_h), (-half_w, half_h)])
    return np.array([pose.x_m, pose.y_m]) + local @ np.array([[c, s], [-s, c]])


def shrink(box: Box, dx: float, dy: float) -> Box:
    """The box with ``dx`` taken off left and right and ``dy`` off top and bottom."""
    return box[0] + dx, box[1] + dy, box[2] - dx, box[3] - dy


def floor_extent(plan: SurveyPlan, camera: Camera, *, margin_mm: float = 60.0,
                 offmap_band_mm: float = 520.0) -> tuple[tuple[float, float], float, float]:
    """The floor to render for a survey: its footprint, a margin, and room for off-map views.

    The margin holds the survey's stop errors and the camera's blur; the
    band beyond the footprint's +x and +y sides holds views that do not see
    any surveyed floor (a 400 × 300 mm view, turned by a few degrees, plus a gap).

    Returns
    -------
    origin_m : (float, float)
        Floor position of the centre of the floor image's pixel (0, 0).
    width_mm, height_mm : float
    """
    x0, y0, x1, y1 = survey_footprint(plan, camera)
    margin, band = margin_mm / 1000.0, offmap_band_mm / 1000.0
    return (x0 - margin, y0 - margin), (x1 - x0 + margin + band) * 1000.0, (y1 - y0 + margin + band) * 1000.0


OFFMAP_BAND_MM = 370.0    # a 400 × 300 mm view turned by 3° and scaled by 3 % (3σ), plus gap and edge
FIT_MARGIN_MM = 20.0      # the survey's stop errors (7.5 mm at 3σ) and the camera's blur


def fitted_plan(width_mm: float, height_mm: float, camera: Camera, *, column_step_mm: float = 280.0,
                stop_step_mm: float = 140.0, margin_mm: float = FIT_MARGIN_MM,
                offmap_band_mm: float = OFFMAP_BAND_MM) -> tuple[SurveyPlan, tuple[float, float]]:
    """The largest survey at the thesis's overlaps that fits a floor of ``width_mm`` × ``height_mm``.

    The survey's footprint keeps ``margin_mm`` from the floor's left, right
    and top edges and is centred left to right; a band of ``offmap_band_mm``
    along the bottom (+y) edge is held out of the survey for the off-map
    queries. The first stop is at floor (0, 0).

    Returns
    -------
    plan : SurveyPlan
    origin_m : (float, float)
        Floor position of the floor's top-left corner (pixel edge, not centre).

    Raises
    ------
    UserError
        When not even one stop fits.
    """
    view_w, view_h = camera.footprint_mm
    room_x = width_mm - 2 * margin_mm - view_w
    room_y = height_mm - margin_mm - offmap_band_mm - view_h
    if room_x < 0 or room_y < 0:
        raise UserError(f"a floor of {width_mm:.0f} x {height_mm:.0f} mm cannot hold a survey view of "
                        f"{view_w:.0f} x {view_h:.0f} mm with its margins and off-map band; use a larger floor")
    columns = int(room_x // column_step_mm) + 1
    stops = int(room_y // stop_step_mm) + 1
    plan = SurveyPlan(columns=columns, stops=stops, column_step_mm=column_step_mm, stop_step_mm=stop_step_mm)
    footprint_w = (columns - 1) * column_step_mm + view_w
    left_mm = (width_mm - footprint_w) / 2 + view_w / 2          # floor edge to the first column
    top_mm = margin_mm + view_h / 2
    return plan, (-left_mm / 1000.0, -top_mm / 1000.0)
