"""How a tracking drive's pictures differ from a survey's: motion smear, and floor beyond the map.

A robot driving at 0.5 m/s under room light smears its picture over the
exposure (:data:`EXPOSURE_S`); a robot that leaves the mapped area sees floor
the map does not hold. Beyond a simulated floor there is no floor to render,
so such a view shows the same floor mirrored (same texture statistics, never
in the map of a floor without mirror symmetry), moved so that the excursion
lies inside it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..session import Pose
from .camera import Camera
from .drives import Drive
from .floors import Floor
from .geometry import shrink
from .optics import Optics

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
    """For each frame whose view leaves the mapped area (``meta["off_map_frames"]``), where it is shown
    and on what: the mirrored floor, each excursion moved so that its farthest point is the floor's
    centre (views that would still reach beyond it are held at its edge)."""
    spans = drive.meta.get("off_map_frames", [])
    if not spans:
        return {}
    beyond = replace(floor, image=np.ascontiguousarray(floor.image[:, ::-1]), layout=None)
    x0, y0, x1, y1 = floor.extent_m()
    half = math.hypot(*camera.footprint_mm) / 2000.0 + 0.002
    lo_x, lo_y, hi_x, hi_y = shrink((x0, y0, x1, y1), half, half)
    centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    views = {}
    for first, last in spans:
        poses = drive.true_poses[drive.frames[first:last + 1]]
        outward = np.hypot(*(poses[:, :2] - centre).T)
        shift = centre - poses[int(np.argmax(outward)), :2]
        for k, pose in enumerate(poses):
            x, y = np.clip(pose[:2] + shift, (lo_x, lo_y), (hi_x, hi_y))
            views[first + k] = (Pose(float(x), float(y), float(pose[2])), beyond)
    return views
