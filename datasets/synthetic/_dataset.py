"""A synthetic dataset: one floor, a survey, queries (normal, optionally hard), off-map queries, a picture.

Procedural floors default to the thesis's survey (9 × 17 stops) on a floor
rendered around it; a photographed texture (or a procedural floor of a
given size) has a fixed size, and the survey plan is fitted to it
(:func:`._geometry.fitted_plan`).
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Callable

from ..._pictures import save_png
from ...errors import UserError
from .. import write_session
from .._plan import SurveyPlan
from ._camera import Camera
from ._floors import FLOOR_KINDS, Floor, render_floor
from ._geometry import fitted_plan, floor_extent
from ._hard import make_hard_queries
from ._held_out import second_photograph
from ._lighting import LightingModel
from ._picture import floor_picture
from ._survey import make_offmap_queries, make_queries, make_survey
from ._textured import TEXTURES, render_texture_floor, texture_size_mm

BETWEEN_QUERIES = 36     # the thesis's test images between columns
THESIS_QUERIES = 189     # ... of 189
FLOORS = FLOOR_KINDS + tuple(TEXTURES)     # every floor record_dataset can render


def between_queries(plan: SurveyPlan) -> int:
    """Queries between columns: the thesis's 36, none when the plan has a single column."""
    return BETWEEN_QUERIES if plan.columns > 1 else 0


def query_split(plan: SurveyPlan, queries: int | None) -> tuple[int, int]:
    """``(within, between)`` columns: the thesis's counts, or ``queries`` shared as the thesis's 153 : 36."""
    if queries is None:
        return len(plan), between_queries(plan)
    between = round(queries * BETWEEN_QUERIES / THESIS_QUERIES) if plan.columns > 1 else 0
    return queries - between, between


def dataset_plan(floor: str = "parquet", *, floor_size_mm: float | None = None, plan: SurveyPlan | None = None,
                 camera: Camera = Camera()) -> SurveyPlan:
    """The survey plan :func:`record_dataset` uses for these arguments."""
    _check_floor(floor, floor_size_mm, plan)
    if floor in TEXTURES or floor_size_mm:
        return fitted_plan(*_fixed_size_mm(floor, floor_size_mm), camera)[0]
    return plan or SurveyPlan()


def planned_frames(plan: SurveyPlan, *, offmap: int = 100, queries: int | None = None, hard: bool = False) -> int:
    """How many frames :func:`record_dataset` renders (for a progress bar)."""
    on_map = sum(query_split(plan, queries))
    return len(plan) + on_map * (2 if hard else 1) + offmap


def _check_floor(floor: str, floor_size_mm: float | None, plan: SurveyPlan | None) -> None:
    if floor not in FLOORS:
        raise UserError(f"--floor {floor!r}: unknown; choose one of {', '.join(FLOORS)}")
    if floor in TEXTURES and floor_size_mm:
        raise UserError(f"--floor-size-m: the {floor} floor has its texture's size; leave the option out")
    if floor_size_mm is not None and floor_size_mm <= 0:
        raise UserError(f"--floor-size-m {floor_size_mm / 1000:g}: must be > 0")
    if plan is not None and (floor in TEXTURES or floor_size_mm):
        raise UserError(f"the {floor} floor has a fixed size and its survey plan is fitted to it; "
                        "do not give --columns or --stops")


def _fixed_size_mm(floor: str, floor_size_mm: float | None) -> tuple[float, float]:
    return texture_size_mm(floor) if floor in TEXTURES else (floor_size_mm, floor_size_mm)


def fitted_floor(floor: str, camera: Camera, *, seed: int = 0,
                 floor_size_mm: float | None = None) -> tuple[Floor, SurveyPlan]:
    """A texture's floor (or a procedural floor of ``floor_size_mm`` square) and the plan fitted to it."""
    width_mm, height_mm = _fixed_size_mm(floor, floor_size_mm)
    plan, (edge_x, edge_y) = fitted_plan(width_mm, height_mm, camera)
    if floor in TEXTURES:
        truth = render_texture_floor(floor)
    else:
        truth = render_floor(floor, width_mm=width_mm, height_mm=height_mm, seed=seed)
    half = truth.mm_per_px / 2000.0                           # origin_m names a pixel's centre, not its edge
    truth = dataclasses.replace(truth, x0_m=edge_x + half, y0_m=edge_y + half)
    return second_photograph(truth, plan, camera), plan


def dataset_floor(plan: SurveyPlan, camera: Camera, *, floor: str = "parquet", seed: int = 0) -> Floor:
    """The floor of a dataset: the survey footprint, a margin and the off-map band."""
    origin, width_mm, height_mm = floor_extent(plan, camera)
    truth = render_floor(floor, width_mm=width_mm, height_mm=height_mm, seed=seed, origin_m=origin)
    return second_photograph(truth, plan, camera)


def dataset_truth(floor: str, camera: Camera, *, seed: int = 0, floor_size_mm: float | None = None,
                  plan: SurveyPlan | None = None) -> tuple[Floor, SurveyPlan]:
    """The floor :func:`record_dataset` renders for these arguments, and its plan (the benchmark
    reads the truth from it, e.g. to find off-map views whose texture the map also holds)."""
    if floor in TEXTURES or floor_size_mm:
        return fitted_floor(floor, camera, seed=seed, floor_size_mm=floor_size_mm)
    plan = plan or SurveyPlan()
    return dataset_floor(plan, camera, floor=floor, seed=seed), plan


def record_dataset(out_dir, *, floor: str = "parquet", seed: int = 0, query_rotation_deg: float = 1.0,
                   query_scale_pct: float = 1.0, offmap: int = 100, image_format: str = "jpeg",
                   jpeg_quality: int = 90, plan: SurveyPlan | None = None, camera: Camera = Camera(),
                   lighting: LightingModel = LightingModel(), sittings: int = 3,
                   progress: Callable[[int], None] | None = None, floor_size_mm: float | None = None,
                   queries: int | None = None, hard: bool = False) -> dict[str, pathlib.Path]:
    """Render a floor and record the thesis's sessions on it.

    Parameters
    ----------
    out_dir : path-like
        Folder to write into (created if missing).
    floor : str
        One of :data:`FLOORS`: a procedural kind (:data:`.floors.FLOOR_KINDS`)
        or a photographed texture (:data:`.textured.TEXTURES`).
    seed : int
        Seeds the floor and every session.
    query_rotation_deg, query_scale_pct : float
        Standard deviations of the queries' yaw (degrees) and scale change (%).
    offmap : int
        Number of off-map queries (0: no ``offmap.mcap``).
    image_format : {"jpeg", "png"}
    jpeg_quality : int
        A webcam's MJPEG stream is about this good.
    plan : SurveyPlan, optional
        Default: the thesis's 9 × 17 stops at 280 / 140 mm; for a texture or
        with ``floor_size_mm``, fitted to the floor (then ``plan`` must be None).
    camera, lighting, sittings
        See :func:`._survey.make_survey`.
    progress : callable, optional
        Called with 1 after each rendered frame.
    floor_size_mm : float, optional
        Render a procedural floor this size square and fit the plan to it.
    queries : int, optional
        On-map queries per set, shared within : between columns as the
        thesis's 153 : 36 (default: one per survey stop, and 36).
    hard : bool
        Also record the hard query set (:mod:`._hard`) at the queries' places.

    Returns
    -------
    dict of str to pathlib.Path
        ``survey``, ``queries``, ``hard`` (when asked), ``offmap`` (when
        ``offmap > 0``) and ``floor`` (the picture).
    """
    _check_floor(floor, floor_size_mm, plan)
    if queries is not None and queries < 1:
        raise UserError(f"--queries {queries}: must be 1 or more")
    if offmap < 0:
        raise UserError(f"--offmap {offmap}: must be 0 or more")
    if query_rotation_deg < 0 or query_scale_pct < 0:
        raise UserError("--query-rotation-deg and --query-scale-pct must be >= 0")
    if sittings < 1:
        raise UserError(f"--sittings {sittings}: must be 1 or more")
    out = pathlib.Path(out_dir)
    truth, plan = dataset_truth(floor, camera, seed=seed, floor_size_mm=floor_size_mm, plan=plan)
    within, between = query_split(plan, queries)
    survey = make_survey(truth, plan, seed=seed, camera=camera, lighting=lighting, sittings=sittings,
                         progress=progress)
    normal = make_queries(truth, plan, seed=seed, rotation_deg=query_rotation_deg,
                          scale_pct=query_scale_pct, between=between, within=within, camera=camera,
                          lighting=lighting, progress=progress)
    sessions = {"survey": survey, "queries": normal}
    if hard:
        sessions["hard"] = make_hard_queries(truth, plan, seed=seed, within=within, between=between,
                                             camera=camera, lighting=lighting, progress=progress)
    if offmap:
        sessions["offmap"] = make_offmap_queries(truth, plan, seed=seed, count=offmap,
                                                 rotation_deg=query_rotation_deg, scale_pct=query_scale_pct,
                                                 camera=camera, lighting=lighting, progress=progress)
    written = {name: write_session(session, out / f"{name}.mcap", image_format=image_format,
                                   jpeg_quality=jpeg_quality)
               for name, session in sessions.items()}
    picture = floor_picture(truth, plan, camera, queries=normal, offmap=sessions.get("offmap"))
    written["floor"] = save_png(picture, out / "floor.png", "floor picture")
    return written
