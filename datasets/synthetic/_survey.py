"""The simulated robot: a survey on several sittings, queries on another day.

Thesis Section 3: 153 survey images, column by column, and 189 test images
"at a different day and time of the day", 153 of them within columns and 36
between columns. Section 5.2 names what goes wrong: light, rotation (the
robot does not drive perfectly straight) and scale (camera tilt). The survey
here is taken in ``sittings`` (the thesis took it over several days), each
with its own light; the queries and the off-map queries share one more day.

Random streams are separate per purpose, so that, for example, changing the
number of off-map queries leaves the survey and the queries as they were.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from ...errors import UserError
from .._plan import SurveyPlan
from .._session import Frame, Pose, Session
from ._camera import Camera, render_view
from ._floors import Floor
from ._geometry import Box, shrink, survey_footprint, view_half_extent
from ._lighting import DayLight, LightingModel
from ._optics import Optics

_SURVEY, _QUERIES, _OFFMAP, _QUERY_DAY = 1, 2, 3, 4     # random streams (the hard set's: .hard)
_FIRST_DAY_NS = 1_767_607_200 * 10**9                   # 2026-01-05 10:00 UTC
_DAY_NS = 86_400 * 10**9
_FRAME_INTERVAL_NS = 2 * 10**9                          # a stop every 2 s
_QUERY_DAY_NS = _FIRST_DAY_NS + 7 * _DAY_NS + 4 * 3600 * 10**9   # a week later, in the afternoon


@dataclass(frozen=True)
class StopErrors:
    """Where the robot really stops, against where its odometry says it is.

    Independent errors per stop, Gaussian, clipped at ``clip_sigmas``: a
    small differential-drive robot stopping on a wooden floor misses its
    target by a few millimetres and turns by a fraction of a degree.
    """

    position_sigma_mm: float = 2.5
    yaw_sigma_deg: float = 0.3
    clip_sigmas: float = 3.0

    @property
    def max_position_mm(self) -> float:
        return self.position_sigma_mm * self.clip_sigmas

    @property
    def max_yaw_deg(self) -> float:
        return self.yaw_sigma_deg * self.clip_sigmas


Progress = Callable[[int], None] | None


def _clipped_normal(rng: np.random.Generator, sigma: float, clip: float, size=None):
    return np.clip(rng.normal(0.0, sigma, size), -clip * sigma, clip * sigma) if sigma else np.zeros(size or ())


def _base_meta(floor: Floor, plan: SurveyPlan, seed: int, camera: Camera) -> dict:
    return {"floor": floor.kind, "seed": int(seed), "plan": plan.to_dict(), "camera": camera.to_dict()}


def _room(plan: SurveyPlan, camera: Camera) -> dict:
    x0, y0, x1, y1 = survey_footprint(plan, camera)
    return {"room_centre_m": ((x0 + x1) / 2, (y0 + y1) / 2), "room_size_m": max(x1 - x0, y1 - y0)}


def make_survey(floor: Floor, plan: SurveyPlan, *, seed: int, camera: Camera = Camera(),
                lighting: LightingModel = LightingModel(), errors: StopErrors = StopErrors(),
                sittings: int = 3, progress: Progress = None) -> Session:
    """Drive the survey plan column by column and take a picture at every stop.

    Parameters
    ----------
    floor : Floor
        Must hold the footprint plus a margin (see :func:`._geometry.floor_extent`).
    plan : SurveyPlan
    seed : int
    camera : Camera
    lighting : LightingModel
        Each sitting draws its own light from it.
    errors : StopErrors
        True stop = nominal stop + error; the recorded pose stays nominal.
    sittings : int
        The columns are split into this many runs of neighbouring columns,
        each on its own day (at most one per column).
    progress : callable, optional
        Called with 1 after every frame.

    Returns
    -------
    Session
        role ``survey``; ``meta["true_poses"]`` lists ``[x, y, yaw]`` per
        frame; ``meta["lighting"]`` the light of each sitting and
        ``meta["sitting_of_column"]`` which sitting took each column.
    """
    if sittings < 1:
        raise UserError(f"sittings={sittings}: must be 1 or more")
    sittings = min(sittings, plan.columns)
    rng = np.random.default_rng([seed, _SURVEY])
    room = _room(plan, camera)
    days = [lighting.draw(rng, **room) for _ in range(sittings)]
    sitting_of_column = np.concatenate([np.full(len(part), i) for i, part in
                                        enumerate(np.array_split(np.arange(plan.columns), sittings))])
    n = len(plan)
    shift = _clipped_normal(rng, errors.position_sigma_mm / 1000.0, errors.clip_sigmas, (n, 2))
    turn = _clipped_normal(rng, math.radians(errors.yaw_sigma_deg), errors.clip_sigmas, n)
    frames, true_poses, taken_in_sitting = [], [], np.zeros(sittings, int)
    for k in range(n):
        nominal = plan.nominal_pose(k)
        true = Pose(nominal.x_m + float(shift[k, 0]), nominal.y_m + float(shift[k, 1]), float(turn[k]))
        sitting = int(sitting_of_column[plan.grid_position(k)[0]])
        stamp = _FIRST_DAY_NS + sitting * _DAY_NS + int(taken_in_sitting[sitting]) * _FRAME_INTERVAL_NS
        taken_in_sitting[sitting] += 1
        image = render_view(floor, true, camera=camera, lighting=days[sitting], rng=rng)
        frames.append(Frame(k, stamp, image, nominal))
        true_poses.append([true.x_m, true.y_m, true.yaw])
        if progress:
            progress(1)
    meta = _base_meta(floor, plan, seed, camera)
    meta.update(true_poses=true_poses, lighting=[d.to_dict() for d in days],
                sitting_of_column=sitting_of_column.tolist(), stop_errors=asdict(errors))
    return Session(frames, camera.mm_per_px, "survey", meta)


def query_day(plan: SurveyPlan, *, seed: int, camera: Camera = Camera(),
              lighting: LightingModel = LightingModel()) -> DayLight:
    """The light of the query day, shared by the queries and the off-map queries."""
    return lighting.draw(np.random.default_rng([seed, _QUERY_DAY]), **_room(plan, camera))


def _query_session(floor: Floor, plan: SurveyPlan, poses: list[Pose], scales: np.ndarray, *,
                   seed: int, stream: int, camera: Camera, day: DayLight, first_stamp: int,
                   progress: Progress, meta: dict, optics: list[Optics] | None = None) -> Session:
    rng = np.random.default_rng([seed, stream, 1])       # flicker and sensor noise
    frames = []
    for k, (pose, scale) in enumerate(zip(poses, scales)):
        image = render_view(floor, pose, camera=camera, lighting=day, rng=rng, scale=float(scale),
                            optics=optics[k] if optics else Optics())
        frames.append(Frame(k, first_stamp + k * _FRAME_INTERVAL_NS, image, pose))
        if progress:
            progress(1)
    full = _base_meta(floor, plan, seed, camera)
    full.update(true_scales=[float(s) for s in scales], lighting=[day.to_dict()], **meta)
    return Session(frames, camera.mm_per_px, "queries", full)


def _turn_and_scale(rng: np.random.Generator, n: int, rotation_deg: float, scale_pct: float):
    yaw = _clipped_normal(rng, math.radians(rotation_deg), 3.0, n)
    scale = 1.0 + _clipped_normal(rng, scale_pct / 100.0, 3.0, n)
    return yaw, scale


def query_poses(plan: SurveyPlan, *, seed: int, rotation_deg: float = 1.0, scale_pct: float = 1.0,
                between: int = 36, band_mm: float = 15.0, inside_margin_mm: float = 10.0,
                camera: Camera = Camera(), within: int | None = None) -> tuple[list[Pose], np.ndarray]:
    """True poses and scales of the queries: ``within`` columns (default one per survey stop), then ``between``.

    Within columns, the queries are shared out over the columns in order
    (the first columns take one more when they do not divide evenly); query
    k of a column's n lies on the column's centre line ± ``band_mm`` (moved
    inwards at the outer columns as far as the view needs to stay inside),
    at the k-th of n equal parts of the column's length (stratified: spread
    over the whole column). Between
    columns, the queries take the midlines in turn and spread along each
    the same way. Every view, turned and scaled, stays ``inside_margin_mm``
    inside the survey's nominal footprint.

    Returns
    -------
    poses : list of Pose
    scales : numpy.ndarray
    """
    if between and plan.columns < 2:
        raise UserError(f"between={between}: a plan of one column has no queries between columns; use 0")
    rng = np.random.default_rng([seed, _QUERIES])
    within = len(plan) if within is None else within
    n = within + between
    yaw, scale = _turn_and_scale(rng, n, rotation_deg, scale_pct)
    centres = plan.column_centres_m()
    per_column = np.full(plan.columns, within // plan.columns) + (np.arange(plan.columns) < within % plan.columns)
    column = np.repeat(np.arange(plan.columns), per_column)
    midlines = max(1, plan.columns - 1)
    midline = np.arange(between) % midlines
    line = np.concatenate([centres[column], ((centres[:-1] + centres[1:]) / 2)[midline]])
    rank = np.concatenate([np.concatenate([np.arange(c) for c in per_column]), np.arange(between) // midlines])
    per_line = np.concatenate([per_column[column], np.bincount(midline, minlength=midlines)[midline]])
    fraction = (rank + rng.random(n)) / per_line
    offset = rng.uniform(-band_mm, band_mm, n) / 1000.0
    footprint = shrink(survey_footprint(plan, camera), inside_margin_mm / 1000.0, inside_margin_mm / 1000.0)
    poses = []
    for k in range(n):
        x_lo, y_lo, x_hi, y_hi = shrink(footprint, *view_half_extent(camera, yaw[k], scale[k]))
        if x_lo > x_hi or y_lo > y_hi:
            raise UserError("survey footprint is too small to hold a query view; use a larger plan")
        x = float(np.clip(line[k] + offset[k], x_lo, x_hi))
        poses.append(Pose(x, float(y_lo + fraction[k] * (y_hi - y_lo)), float(yaw[k])))
    return poses, scale


def make_queries(floor: Floor, plan: SurveyPlan, *, seed: int, rotation_deg: float = 1.0,
                 scale_pct: float = 1.0, between: int = 36, band_mm: float = 15.0,
                 inside_margin_mm: float = 10.0, camera: Camera = Camera(),
                 lighting: LightingModel = LightingModel(), progress: Progress = None,
                 within: int | None = None) -> Session:
    """Test images of another day: within columns, then between columns.

    Parameters
    ----------
    floor, plan, seed
    rotation_deg : float
        Standard deviation of the query yaw (clipped at 3σ).
    scale_pct : float
        Standard deviation of the scale change in percent (camera tilt and
        height; clipped at 3σ).
    between : int
        Number of queries between columns (the thesis: 36).
    within : int, optional
        Number of queries within columns (default: one per survey stop, the thesis's).
    band_mm, inside_margin_mm
        See :func:`query_poses`.
    camera, lighting, progress
        As for :func:`make_survey`.

    Returns
    -------
    Session
        role ``queries``, frames in order: ``len(plan)`` within columns
        (column by column, y increasing), then ``between`` between columns.
        Poses are the truth; ``meta["true_scales"]`` the scale of each frame,
        ``meta["within"]`` / ``meta["between"]`` the counts.
    """
    poses, scales = query_poses(plan, seed=seed, rotation_deg=rotation_deg, scale_pct=scale_pct,
                                between=between, band_mm=band_mm, inside_margin_mm=inside_margin_mm,
                                camera=camera, within=within)
    day = query_day(plan, seed=seed, camera=camera, lighting=lighting)
    return _query_session(floor, plan, poses, scales, seed=seed, stream=_QUERIES, camera=camera, day=day,
                          first_stamp=_QUERY_DAY_NS, progress=progress,
                          meta={"rotation_deg": rotation_deg, "scale_pct": scale_pct,
                                "within": len(poses) - between,
                                "between": between, "offmap": False})


def offmap_regions(floor_box: Box, plan: SurveyPlan, camera: Camera, half_extent: tuple[float, float], *,
                   gap_mm: float = 20.0, edge_mm: float = 8.0) -> list[Box]:
    """Boxes of view centres whose views stay on the floor and off the survey's footprint.

    A view lies off the footprint when all its corners are beyond one side of
    it (by ``gap_mm``, which holds the survey's stop errors); it stays
    ``edge_mm`` inside the floor's edge (``floor_box``) for the camera's blur.
    """
    hx, hy = half_extent
    gap, edge = gap_mm / 1000.0, edge_mm / 1000.0
    fx0, fy0, fx1, fy1 = shrink(floor_box, hx + edge, hy + edge)
    sx0, sy0, sx1, sy1 = survey_footprint(plan, camera)
    candidates = [(fx0, fy0, min(fx1, sx0 - gap - hx), fy1),            # left of the footprint
                  (max(fx0, sx1 + gap + hx), fy0, fx1, fy1),            # right
                  (fx0, fy0, fx1, min(fy1, sy0 - gap - hy)),            # above
                  (fx0, max(fy0, sy1 + gap + hy), fx1, fy1)]            # below
    return [box for box in candidates if box[2] > box[0] and box[3] > box[1]]


def offmap_poses(floor_box: Box, plan: SurveyPlan, *, seed: int, count: int = 100,
                 rotation_deg: float = 1.0, scale_pct: float = 1.0, gap_mm: float = 20.0,
                 camera: Camera = Camera()) -> tuple[list[Pose], np.ndarray]:
    """True poses and scales of views on the floor ``floor_box`` that see none of the survey.

    Each view picks one of :func:`offmap_regions` with probability in
    proportion to its area, then a uniform centre in it.

    Raises
    ------
    UserError
        When the floor has no room outside the footprint.
    """
    rng = np.random.default_rng([seed, _OFFMAP])
    yaw, scale = _turn_and_scale(rng, count, rotation_deg, scale_pct)
    poses = []
    for k in range(count):
        boxes = offmap_regions(floor_box, plan, camera, view_half_extent(camera, yaw[k], scale[k]),
                               gap_mm=gap_mm)
        if not boxes:
            raise UserError(f"floor {tuple(round(v, 3) for v in floor_box)} m has no room for views off the "
                            "survey footprint; render it with datasets.synthetic.geometry.floor_extent")
        areas = np.array([(b[2] - b[0]) * (b[3] - b[1]) for b in boxes])
        x0, y0, x1, y1 = boxes[rng.choice(len(boxes), p=areas / areas.sum())]
        poses.append(Pose(float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)), float(yaw[k])))
    return poses, scale


def make_offmap_queries(floor: Floor, plan: SurveyPlan, *, seed: int, count: int = 100,
                        rotation_deg: float = 1.0, scale_pct: float = 1.0, gap_mm: float = 20.0,
                        camera: Camera = Camera(), lighting: LightingModel = LightingModel(),
                        progress: Progress = None) -> Session:
    """Queries of the query day on floor the survey never saw (a null set for localization).

    Parameters
    ----------
    count : int
        Number of views.
    gap_mm : float
        Every view stays at least this far from the survey's nominal footprint.
    Other parameters as for :func:`make_queries`.

    Returns
    -------
    Session
        role ``queries`` with ``meta["offmap"] = True``.
    """
    poses, scales = offmap_poses(floor.extent_m(), plan, seed=seed, count=count, rotation_deg=rotation_deg,
                                 scale_pct=scale_pct, gap_mm=gap_mm, camera=camera)
    day = query_day(plan, seed=seed, camera=camera, lighting=lighting)
    return _query_session(floor, plan, poses, scales, seed=seed, stream=_OFFMAP, camera=camera, day=day,
                          first_stamp=_QUERY_DAY_NS + 3600 * 10**9,       # an hour after the queries began
                          progress=progress, meta={"rotation_deg": rotation_deg, "scale_pct": scale_pct,
                                                   "offmap": True})
