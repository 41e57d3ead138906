"""The default synthetic dataset: one floor, a survey, queries, off-map queries, a picture."""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import cv2

from .. import write_session
from ..atomic import atomic_path
from ..errors import UserError
from ..plan import SurveyPlan
from .camera import Camera
from .floors import FLOOR_KINDS, Floor, render_floor
from .geometry import floor_extent
from .lighting import LightingModel
from .picture import floor_picture
from .survey import make_offmap_queries, make_queries, make_survey

BETWEEN_QUERIES = 36     # the thesis's test images between columns


def between_queries(plan: SurveyPlan) -> int:
    """Queries between columns: the thesis's 36, none when the plan has a single column."""
    return BETWEEN_QUERIES if plan.columns > 1 else 0


def planned_frames(plan: SurveyPlan, *, offmap: int = 100) -> int:
    """How many frames :func:`record_dataset` renders (for a progress bar)."""
    return len(plan) + len(plan) + between_queries(plan) + offmap


def dataset_floor(plan: SurveyPlan, camera: Camera, *, floor: str = "parquet", seed: int = 0) -> Floor:
    """The floor of a dataset: the survey footprint, a margin and the off-map band."""
    origin, width_mm, height_mm = floor_extent(plan, camera)
    return render_floor(floor, width_mm=width_mm, height_mm=height_mm, seed=seed, origin_m=origin)


def record_dataset(out_dir, *, floor: str = "parquet", seed: int = 0, query_rotation_deg: float = 1.0,
                   query_scale_pct: float = 1.0, offmap: int = 100, image_format: str = "jpeg",
                   jpeg_quality: int = 90, plan: SurveyPlan | None = None, camera: Camera = Camera(),
                   lighting: LightingModel = LightingModel(), sittings: int = 3,
                   progress: Callable[[int], None] | None = None) -> dict[str, pathlib.Path]:
    """Render a floor and record the thesis's sessions on it.

    Parameters
    ----------
    out_dir : path-like
        Folder to write into (created if missing).
    floor : str
        Floor kind, one of :data:`.floors.FLOOR_KINDS`.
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
        Default: the thesis's 9 × 17 stops at 280 / 140 mm.
    camera, lighting, sittings
        See :func:`.survey.make_survey`.
    progress : callable, optional
        Called with 1 after each rendered frame.

    Returns
    -------
    dict of str to pathlib.Path
        ``survey``, ``queries``, ``offmap`` (when ``offmap > 0``) and ``floor`` (the picture).
    """
    if floor not in FLOOR_KINDS:
        raise UserError(f"--floor {floor!r}: unknown; choose one of {', '.join(FLOOR_KINDS)}")
    if offmap < 0:
        raise UserError(f"--offmap {offmap}: must be 0 or more")
    if query_rotation_deg < 0 or query_scale_pct < 0:
        raise UserError("--query-rotation-deg and --query-scale-pct must be >= 0")
    if sittings < 1:
        raise UserError(f"--sittings {sittings}: must be 1 or more")
    plan = plan or SurveyPlan()
    out = pathlib.Path(out_dir)
    truth = dataset_floor(plan, camera, floor=floor, seed=seed)
    survey = make_survey(truth, plan, seed=seed, camera=camera, lighting=lighting, sittings=sittings,
                         progress=progress)
    queries = make_queries(truth, plan, seed=seed, rotation_deg=query_rotation_deg,
                           scale_pct=query_scale_pct, between=between_queries(plan), camera=camera,
                           lighting=lighting, progress=progress)
    sessions = {"survey": survey, "queries": queries}
    if offmap:
        sessions["offmap"] = make_offmap_queries(truth, plan, seed=seed, count=offmap,
                                                 rotation_deg=query_rotation_deg, scale_pct=query_scale_pct,
                                                 camera=camera, lighting=lighting, progress=progress)
    written = {name: write_session(session, out / f"{name}.mcap", image_format=image_format,
                                   jpeg_quality=jpeg_quality)
               for name, session in sessions.items()}
    picture = floor_picture(truth, plan, camera, queries=queries, offmap=sessions.get("offmap"))
    ok, encoded = cv2.imencode(".png", picture)
    if not ok:
        raise RuntimeError("OpenCV could not encode the floor picture as PNG")
    written["floor"] = out / "floor.png"
    with atomic_path(written["floor"]) as tmp:
        tmp.write_bytes(encoded.tobytes())
    return written
