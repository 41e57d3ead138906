"""Off-map floor that holds none of the map's texture: a second photograph of the same material.

A floor whose texture repeats (laminate's eight prints, the clone-stamped
``stone``) would carry its repeats across the survey's edge, so an
"off-map" view could show texture the map holds, and locating it would be
finding a copy, not a false place. For such floors everything beyond the
survey's footprint (and a gap) is replaced by a second rendering of the
same kind with another seed, as if the band had been photographed from
another slab or laid from another batch of prints: the off-map set is then
a null set by construction, and "off-map located" counts false locations.
Floors whose every board or chip is its own (parquet, terrazzo, the plank
deck) need no second photograph: their off-map band is a distinct region.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from .._plan import SurveyPlan
from ._camera import Camera
from ._floors import Floor, render_floor
from ._geometry import survey_footprint

#: Floor kinds whose off-map band is a second photograph.
HELD_OUT_KINDS = ("laminate", "stone")
#: The survey's texture reaches this far beyond its footprint (its stop errors, 7.5 mm at 3σ,
#: and blur); the second photograph begins there. Off-map views begin 20 mm beyond the footprint.
GAP_MM = 12.0
#: Width of the feathered seam between the two photographs (standard deviation, mm).
SEAM_MM = 1.5
#: Added to the floor's seed for the second photograph.
SECOND_SEED = 7919


def second_photograph(truth: Floor, plan: SurveyPlan, camera: Camera) -> Floor:
    """``truth`` with the floor beyond the survey's footprint (plus :data:`GAP_MM`) rendered again
    with another seed; ``truth`` itself for kinds not in :data:`HELD_OUT_KINDS`.

    Parameters
    ----------
    truth : Floor
        The rendered floor, placed (its ``x0_m, y0_m`` set).
    plan, camera
        The survey whose footprint keeps the first photograph.

    Returns
    -------
    Floor
        The same size, place and seed; ``layout`` stays the first photograph's.
    """
    if truth.kind not in HELD_OUT_KINDS:
        return truth
    other = render_floor(truth.kind, width_mm=truth.width_mm, height_mm=truth.height_mm,
                         mm_per_px=truth.mm_per_px, seed=truth.seed + SECOND_SEED)
    x0, y0, x1, y1 = survey_footprint(plan, camera)
    gap = GAP_MM / 1000.0
    cols, rows = truth.to_pixel(np.array([x0 - gap, x1 + gap]), np.array([y0 - gap, y1 + gap]))
    height, width = truth.image.shape[:2]
    c0, c1 = np.clip(np.round(cols), 0, width).astype(int)
    r0, r1 = np.clip(np.round(rows), 0, height).astype(int)
    weight = np.zeros((height, width), np.float32)
    weight[r0:r1, c0:c1] = 1.0
    weight = cv2.GaussianBlur(weight, (0, 0), SEAM_MM / truth.mm_per_px)
    image = cv2.blendLinear(truth.image, other.image, weight, 1.0 - weight)
    return dataclasses.replace(truth, image=image)
