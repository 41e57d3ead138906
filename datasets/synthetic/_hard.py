"""The ``hard`` query set: the queries' places on a day with sun, taken by a moving, imperfect webcam.

The ``normal`` queries are the thesis's test images: another day, the
robot at rest. ``hard`` adds what a real robot meets, each from physics
(docs/synthetic-data.md, "The hard query set"): a sloppier heading and
camera height, low sun through a window casting bar shadows across the
floor, a lens focused too far, the robot moving during the exposure, the
lens's uncorrected barrel distortion, and auto exposure stepping between
frames. The views lie where the normal queries lie (the same random
draws, turned and scaled more), so the two sets compare place by place.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from .._plan import SurveyPlan
from .._session import Session
from ._camera import Camera
from ._floors import Floor
from ._lighting import LightingModel
from ._optics import Optics
from ._survey import _QUERIES, _QUERY_DAY_NS, _query_session, _room, query_poses

_HARD_DAY, _HARD_OPTICS = 5, 6      # random streams (see .survey)


@dataclass(frozen=True)
class HardConditions:
    """Magnitudes of the hard set's nuisances (reasons in docs/synthetic-data.md).

    Attributes
    ----------
    rotation_deg, scale_pct : float
        Standard deviations of the queries' yaw and scale (clipped at 3σ).
    sun : (float, float)
        Range of the sunlit floor's extra light over the shade's (see
        :class:`._lighting.DayLight`).
    defocus_radius_px : (float, float)
        Range of the blur disc's radius per frame.
    motion_blur_px : (float, float)
        Range of the smear's length per frame, along the direction of travel.
    k1 : float
        Radial distortion of the lens.
    exposure_step_ev, exposure_step_probability, exposure_steps_max
        Auto exposure moves by one step of ``exposure_step_ev`` between two
        frames with this probability, at most this many steps from the start.
    inside_margin_mm : float
        Views stay this far inside the survey's footprint: the normal 10 mm
        plus the 6 mm that barrel distortion widens a corner's view.
    """

    rotation_deg: float = 3.0
    scale_pct: float = 2.0
    sun: tuple[float, float] = (0.5, 2.0)
    defocus_radius_px: tuple[float, float] = (0.8, 1.2)
    motion_blur_px: tuple[float, float] = (0.0, 3.0)
    k1: float = -0.05
    exposure_step_ev: float = 1 / 3
    exposure_step_probability: float = 0.3
    exposure_steps_max: int = 3
    inside_margin_mm: float = 16.0

    def to_dict(self) -> dict:
        return asdict(self)


def frame_optics(rng: np.random.Generator, count: int, hard: HardConditions) -> list[Optics]:
    """Each frame's defocus, smear, distortion and auto-exposure state.

    The exposure is a walk in whole steps: between two frames it stays, or
    moves one step up or down (towards the start when at the limit).
    """
    steps, level = [], 0
    for _ in range(count):
        steps.append(level)
        if rng.random() < hard.exposure_step_probability:
            move = int(rng.choice([-1, 1]))
            level = level + move if abs(level + move) <= hard.exposure_steps_max else level - move
    radius = rng.uniform(*hard.defocus_radius_px, count)
    smear = rng.uniform(*hard.motion_blur_px, count)
    heading = rng.choice([math.pi / 2, -math.pi / 2], count)      # driving up or down a column
    return [Optics(defocus_radius_px=float(r), motion_blur_px=float(m), travel_angle=float(h), k1=hard.k1,
                   exposure=float(2.0 ** (hard.exposure_step_ev * n)))
            for r, m, h, n in zip(radius, smear, heading, steps)]


def make_hard_queries(floor: Floor, plan: SurveyPlan, *, seed: int, within: int | None = None,
                      between: int = 36, camera: Camera = Camera(), lighting: LightingModel = LightingModel(),
                      hard: HardConditions = HardConditions(), progress=None) -> Session:
    """The hard query set: where the normal queries are, under :class:`HardConditions`.

    Parameters
    ----------
    floor, plan, seed
        As for :func:`._survey.make_queries`.
    within, between : int
        Queries within columns (default: one per survey stop) and between.
    camera, lighting
        The camera and the day-to-day light; the sun is added to the light.
    hard : HardConditions
    progress : callable, optional

    Returns
    -------
    Session
        role ``queries``; ``meta["set"] = "hard"``, ``meta["optics"]`` each
        frame's :class:`Optics`, ``meta["hard"]`` the conditions.
    """
    poses, scales = query_poses(plan, seed=seed, rotation_deg=hard.rotation_deg, scale_pct=hard.scale_pct,
                                between=between, inside_margin_mm=hard.inside_margin_mm, camera=camera,
                                within=within)
    day = replace(lighting, sun=hard.sun).draw(np.random.default_rng([seed, _HARD_DAY]), **_room(plan, camera))
    optics = frame_optics(np.random.default_rng([seed, _HARD_OPTICS]), len(poses), hard)
    return _query_session(floor, plan, poses, scales, seed=seed, stream=_QUERIES + 10 * _HARD_DAY,
                          camera=camera, day=day, first_stamp=_QUERY_DAY_NS + 86_400 * 10**9,   # the next day
                          progress=progress, optics=optics,
                          meta={"set": "hard", "rotation_deg": hard.rotation_deg, "scale_pct": hard.scale_pct,
                                "within": len(poses) - between, "between": between, "offmap": False,
                                "hard": hard.to_dict(), "optics": [o.to_dict() for o in optics]})
