"""How a tracking drive's pictures differ from a survey's: motion smear, and floor beyond the map.

A robot driving at 0.5 m/s under room light smears its picture over the
exposure (:data:`EXPOSURE_S`); a robot that leaves the mapped area sees floor
the map does not hold. Beyond a simulated floor there is no floor to render,
so the floor is extended by its own mirror image at its edges (same texture
statistics, never in the map of a floor without mirror symmetry), and a view
that crosses the edge shows both.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .._session import Pose
from ._camera import Camera
from ._drives import Drive
from ._floors import Floor
from ._optics import Optics

#: Exposure of a ground camera under room light (1/250 s): at 0.5 m/s the floor moves 2 mm, 1.6 px at
#: 1.25 mm/px, during one picture.
EXPOSURE_S = 0.004


def motion_smear(drive: Drive, tick: int, camera: Camera) -> Optics:
    """The smear of the picture at ``tick``: the true speed over :data:`EXPOSURE_S`, along the travel."""
    n = len(drive.true_poses)
    a, b = max(tick - 1, 0), min(tick + 1, n - 1)
    if drive.lifted[a] or drive.lifted[b]:       # beside a kidnap: the one-sided difference
        a, b = (tick, b) if not drive.lifted[b] else (a, tick)
    seconds = (drive.stamps_ns[b] - drive.stamps_ns[a]) / 1e9
    if b == a or seconds <= 0:
        return Optics()
    dx, dy = drive.true_poses[b, :2] - drive.true_poses[a, :2]
    speed = math.hypot(dx, dy) / seconds
    return Optics(motion_blur_px=speed * EXPOSURE_S * 1000.0 / camera.mm_per_px, travel_angle=math.atan2(dy, dx))


def off_map_views(drive: Drive, floor: Floor, camera: Camera) -> dict[int, tuple[Pose, Floor]]:
    """For each frame whose view leaves the mapped area (``meta["off_map_frames"]``), its true pose on the
    floor extended beyond its edges by its own mirror image (:func:`extended_floor`): the part of the
    view over the mapped floor shows it, the rest shows floor the map does not hold."""
    spans = drive.meta.get("off_map_frames", [])
    if not spans:
        return {}
    poses = [drive.true_poses[drive.frames[k]] for first, last in spans for k in range(first, last + 1)]
    x0, y0, x1, y1 = floor.extent_m()
    half = math.hypot(*camera.footprint_mm) / 2000.0
    reach = max(max(x0 - p[0], p[0] - x1, y0 - p[1], p[1] - y1) for p in poses) + half + 0.01
    wider = extended_floor(floor, max(reach, 0.0))
    views = {}
    for first, last in spans:
        for k in range(first, last + 1):
            views[k] = (Pose(*map(float, drive.true_poses[drive.frames[k]])), wider)
    return views


def extended_floor(floor: Floor, margin_m: float) -> Floor:
    """``floor`` with ``margin_m`` more on every side, filled by the floor mirrored at its edges (the same
    texture statistics; a mirrored patch is no turned or shifted copy of any patch of the map)."""
    pad = int(math.ceil(margin_m * 1000.0 / floor.mm_per_px))
    image = np.pad(floor.image, ((pad, pad), (pad, pad), (0, 0)), mode="symmetric")
    shift = pad * floor.mm_per_px / 1000.0
    return replace(floor, image=image, x0_m=floor.x0_m - shift, y0_m=floor.y0_m - shift, layout=None)
