"""Simulated drives as sessions: rendered, written as a robot's bag (images + ``/odom``), with queries.

A drive's file is what a ROS 2 robot records: ``sensor_msgs/msg/CompressedImage``
on ``/camera/image/compressed`` and ``nav_msgs/msg/Odometry`` on ``/odom`` at
every odometry tick (the camera fires at some of them; an image and its
odometry share the header stamp). The recorded pose of a frame is its
odometry; the truth is in ``meta["true_poses"]``. Frames are rendered and
written one at a time, so a two-minute 30 Hz drive never sits in memory.
"""

from __future__ import annotations

import pathlib
import sys
from collections.abc import Callable, Iterator

import numpy as np

from ..._pictures import save_png
from ...errors import UserError
from .. import write_session
from .._atomic import atomic_path
from .._frames import READING_FLOOR
from .._mcap_io import IMAGE_TOPIC, ODOMETRY_TOPIC, Ros2Writer
from .._plan import SurveyPlan
from .._session import Frame, Pose, Session
from ._camera import Camera, render_view
from ._dataset import dataset_floor, dataset_plan, fitted_floor
from ._drive_picture import drive_picture
from ._drive_queries import Coverage, free_offmap_poses, free_query_poses
from ._drives import Drive, Motion, OdometryErrors, random_walk_drive, serpentine_drive
from ._floors import Floor
from ._geometry import Box, survey_footprint
from ._lighting import DayLight, LightingModel
from ._optics import Optics
from ._survey import _FIRST_DAY_NS, _QUERY_DAY_NS
from ._textured import TEXTURES
from ._tracking_drive import tracking_drive
from ._tracking_render import motion_smear, off_map_views

PATHS = ("serpentine", "random-walk")
#: Queries of a drive dataset unless asked otherwise: on a serpentine, 100 on lanes and 100 between.
DRIVE_QUERIES = 200
_SURVEY_DAY, _QUERY_DAY, _TRACK_DAY = 31, 32, 33          # random streams of the light and sensor noise
_TRACK_START_NS = _QUERY_DAY_NS + 2 * 3600 * 10**9         # two hours after the queries

Progress = Callable[[int], None] | None


def default_area(plan: SurveyPlan = SurveyPlan(), camera: Camera = Camera()) -> Box:
    """The floor a drive covers: a grid plan's footprint (by default the thesis's), so that with
    the same seed the floor is that of the grid dataset and maps and queries can be compared."""
    return survey_footprint(plan, camera)


def drive_floor(floor: str = "parquet", *, plan: SurveyPlan | None = None, floor_size_mm: float | None = None,
                seed: int = 0, camera: Camera = Camera()) -> tuple[Floor, Box]:
    """The floor of a drive dataset and the area the drive covers: the grid dataset's floor for the
    same arguments (:func:`._dataset.record_dataset`), and its survey plan's footprint."""
    plan = dataset_plan(floor, floor_size_mm=floor_size_mm, plan=plan, camera=camera)
    if floor in TEXTURES or floor_size_mm:
        truth, plan = fitted_floor(floor, camera, seed=seed, floor_size_mm=floor_size_mm)
    else:
        truth = dataset_floor(plan, camera, floor=floor, seed=seed)
    return truth, default_area(plan, camera)


def _room(area: Box) -> dict:
    return {"room_centre_m": ((area[0] + area[2]) / 2, (area[1] + area[3]) / 2),
            "room_size_m": max(area[2] - area[0], area[3] - area[1])}


def day_light(area: Box, *, seed: int, stream: int, lighting: LightingModel = LightingModel()) -> DayLight:
    """The light of one day of driving (a survey drive is one sitting)."""
    return lighting.draw(np.random.default_rng([seed, stream]), **_room(area))


def drive_frames(drive: Drive, floor: Floor, *, camera: Camera, light: DayLight,
                 rng: np.random.Generator) -> Iterator[tuple[int, Frame]]:
    """``(tick, frame)`` for every picture of the drive, rendered at the true pose; the frame's
    pose is the odometry. A tracking drive's pictures are smeared by the motion during the exposure,
    and those whose view leaves the mapped area show floor the map does not hold
    (:func:`._tracking_render.off_map_view`)."""
    tracking = drive.meta.get("path") == "tracking"
    off_map = off_map_views(drive, floor, camera) if tracking else {}
    for index, tick in enumerate(drive.frames):
        true = Pose(*map(float, drive.true_poses[tick]))
        optics = motion_smear(drive, int(tick), camera) if tracking else Optics()
        where, shown = off_map.get(index, (true, floor))
        image = render_view(shown, where, camera=camera, lighting=light, rng=rng, optics=optics)
        yield int(tick), Frame(index, int(drive.stamps_ns[tick]), image, Pose(*map(float, drive.odometry[tick])))


def drive_meta(drive: Drive, floor: Floor, camera: Camera, seed: int, light: DayLight) -> dict:
    """The session metadata of a drive: what it is, the truth per frame, the light, and that its odometry is
    the camera's pose in the image floor (``frames``)."""
    return {"frames": READING_FLOOR, "floor": floor.kind, "seed": int(seed), "camera": camera.to_dict(), "pose_source": "odometry",
            "true_poses": drive.true_poses[drive.frames].tolist(), "lighting": [light.to_dict()],
            **drive.meta}


def drive_session(drive: Drive, floor: Floor, *, role: str = "survey", camera: Camera = Camera(),
                  seed: int = 0, lighting: LightingModel = LightingModel()) -> Session:
    """A drive as an in-memory :class:`Session` (frames' poses = odometry), for small drives and tests."""
    light = day_light(floor.extent_m(), seed=seed, stream=_SURVEY_DAY, lighting=lighting)
    rng = np.random.default_rng([seed, _SURVEY_DAY, 1])
    frames = [frame for _, frame in drive_frames(drive, floor, camera=camera, light=light, rng=rng)]
    return Session(frames, camera.mm_per_px, role, drive_meta(drive, floor, camera, seed, light))


def write_drive(drive: Drive, floor: Floor, path, *, role: str = "survey", camera: Camera = Camera(),
                seed: int = 0, stream: int = _SURVEY_DAY, lighting: LightingModel = LightingModel(),
                image_format: str = "jpeg", jpeg_quality: int = 90, progress: Progress = None) -> pathlib.Path:
    """Render a drive and write it as a robot's bag, atomically.

    Parameters
    ----------
    drive : Drive
    floor : Floor
    path : path-like
        Output ``.mcap``.
    role : {"survey", "queries"}
    camera, seed, stream, lighting
        The camera; the seed and random stream of the day's light and the sensor noise.
    image_format, jpeg_quality
        As for :func:`datasets.write_session`.
    progress : callable, optional
        Called with 1 after each frame.

    Returns
    -------
    pathlib.Path
    """
    light = day_light(floor.extent_m(), seed=seed, stream=stream, lighting=lighting)
    rng = np.random.default_rng([seed, stream, 1])
    path = pathlib.Path(path)
    frames = drive_frames(drive, floor, camera=camera, light=light, rng=rng)
    pending = next(frames, None)
    with atomic_path(path) as tmp:
        with Ros2Writer(tmp, role=role, mm_per_px=camera.mm_per_px, image_format=image_format,
                        compression="none", jpeg_quality=jpeg_quality,
                        meta=drive_meta(drive, floor, camera, seed, light)) as writer:
            for tick, stamp in enumerate(drive.stamps_ns):
                odometry = Pose(*map(float, drive.odometry[tick]))
                writer.add_odometry(ODOMETRY_TOPIC, int(stamp), odometry, speed_m_s=float(drive.twist[tick, 0]),
                                    yaw_rate=float(drive.twist[tick, 1]))
                if pending is not None and pending[0] == tick:
                    writer.add_image(IMAGE_TOPIC, int(stamp), pending[1].image, what=f"frame {pending[1].index}")
                    pending = next(frames, None)
                    if progress:
                        progress(1)
    return path


def true_pose_session(session: Session) -> Session:
    """The session with every frame's pose replaced by its true pose (``meta["true_poses"]``).

    Raises
    ------
    UserError
        When the session carries no true poses (it is not synthetic).
    """
    truth = session.meta.get("true_poses")
    if truth is None or len(truth) != len(session.frames):
        raise UserError("session has no meta['true_poses'] for every frame; only synthetic sessions carry them")
    frames = [Frame(f.index, f.stamp_ns, f.image, Pose(*map(float, t))) for f, t in zip(session.frames, truth)]
    return Session(frames, session.mm_per_px, session.role, dict(session.meta))


def make_drive(path: str, area: Box, *, camera: Camera = Camera(), seed: int = 0, overlap: float = 0.5,
               lane_spacing_mm: float = 200.0, length_m: float = 30.0, motion: Motion = Motion(),
               errors: OdometryErrors = OdometryErrors()) -> Drive:
    """The survey drive named ``path`` (one of :data:`PATHS`) over ``area``."""
    if path == "serpentine":
        return serpentine_drive(area, camera=camera, overlap=overlap, lane_spacing_mm=lane_spacing_mm,
                                motion=motion, errors=errors, seed=seed, first_stamp_ns=_FIRST_DAY_NS)
    if path == "random-walk":
        return random_walk_drive(area, camera=camera, length_m=length_m, overlap=overlap, motion=motion,
                                 errors=errors, seed=seed, first_stamp_ns=_FIRST_DAY_NS)
    raise UserError(f"--path {path!r}: unknown; choose one of grid, {', '.join(PATHS)}")


def query_session(floor: Floor, poses: list[Pose], scales: np.ndarray, *, camera: Camera, seed: int,
                  first_stamp: int, light: DayLight, meta: dict, progress: Progress = None) -> Session:
    """Render queries (true poses recorded) at ``poses`` with ``scales``, two seconds apart."""
    rng = np.random.default_rng([seed, _QUERY_DAY, len(poses), 1])
    frames = []
    for k, (pose, scale) in enumerate(zip(poses, scales)):
        image = render_view(floor, pose, camera=camera, lighting=light, rng=rng, scale=float(scale))
        frames.append(Frame(k, first_stamp + k * 2 * 10**9, image, pose))
        if progress:
            progress(1)
    full = {"floor": floor.kind, "seed": int(seed), "camera": camera.to_dict(), "lighting": [light.to_dict()],
            "true_scales": [float(s) for s in scales], "heading": "uniform", **meta}
    return Session(frames, camera.mm_per_px, "queries", full)


def planned_drive_frames(drive: Drive, *, queries: int, offmap: int, tracking: Drive | None) -> int:
    """How many frames :func:`record_drive_dataset` renders (for a progress bar)."""
    return len(drive.frames) + queries + offmap + (len(tracking.frames) if tracking is not None else 0)


def record_drive_dataset(out_dir, drive: Drive, floor: Floor, *, camera: Camera = Camera(), seed: int = 0,
                         queries: int = 200, offmap: int = 100, scale_pct: float = 1.0,
                         tracking: Drive | None = None, image_format: str = "jpeg", jpeg_quality: int = 90,
                         lighting: LightingModel = LightingModel(),
                         progress: Progress = None) -> dict[str, pathlib.Path]:
    """Write a drive survey, queries at any heading inside its coverage, off-map queries, a picture.

    Parameters
    ----------
    out_dir : path-like
    drive, floor
        The survey drive and the floor it drove on (:func:`make_drive`, :func:`drive_floor`).
    camera, seed, lighting
        The camera; the seed of the light, the sensor noise and the queries' places.
    queries, offmap : int
        How many queries inside the drive's coverage and off it (0: none).
    scale_pct : float
        Standard deviation of the queries' scale change (camera tilt, height).
    tracking : Drive, optional
        Also written, as ``tracking.mcap`` (role ``queries``, poses = odometry).
    image_format, jpeg_quality, progress
        As for :func:`write_drive`.

    Returns
    -------
    dict of str to pathlib.Path
        ``survey``, ``queries`` (when ``queries > 0``), ``offmap`` (when ``offmap > 0``), ``tracking``
        (when given) and ``floor`` (the picture).
    """
    out = pathlib.Path(out_dir)
    written = {"survey": write_drive(drive, floor, out / "survey.mcap", camera=camera, seed=seed,
                                     lighting=lighting, image_format=image_format, jpeg_quality=jpeg_quality,
                                     progress=progress)}
    coverage = Coverage([Pose(*map(float, p)) for p in drive.true_poses[drive.frames]], camera, floor.extent_m())
    light = day_light(floor.extent_m(), seed=seed, stream=_QUERY_DAY, lighting=lighting)
    common = {"path": drive.meta["path"], "lanes": drive.meta.get("lanes", [])}
    sessions = {}
    if queries:
        poses, scales, where = free_query_poses(coverage, seed=seed, count=queries,
                                                lanes=drive.meta.get("lanes"), scale_pct=scale_pct)
        sessions["queries"] = query_session(floor, poses, scales, camera=camera, seed=seed, light=light,
                                            first_stamp=_QUERY_DAY_NS, progress=progress,
                                            meta={**common, "where": where, "offmap": False})
    if offmap:
        off, off_scales = free_offmap_poses(coverage, seed=seed, count=offmap, scale_pct=scale_pct)
        sessions["offmap"] = query_session(floor, off, off_scales, camera=camera, seed=seed, light=light,
                                           first_stamp=_QUERY_DAY_NS + 3600 * 10**9, progress=progress,
                                           meta={**common, "offmap": True})
    for name, session in sessions.items():
        written[name] = write_session(session, out / f"{name}.mcap", image_format=image_format,
                                      jpeg_quality=jpeg_quality)
    if tracking is not None:
        written["tracking"] = write_drive(tracking, floor, out / "tracking.mcap", role="queries", camera=camera,
                                          seed=seed, stream=_TRACK_DAY, lighting=lighting,
                                          image_format=image_format, jpeg_quality=jpeg_quality, progress=progress)
    picture = drive_picture(floor, drive, camera, queries=sessions.get("queries"), offmap=sessions.get("offmap"))
    written["floor"] = save_png(picture, out / "floor.png", "floor picture")
    return written


def make_tracking_drive(area: Box, *, seed: int = 0, duration_s: float = 130.0, rate_hz: float = 30.0,
                        camera: Camera = Camera(), motion: Motion = Motion(),
                        errors: OdometryErrors = OdometryErrors()) -> Drive:
    """The tracking drive of a dataset: :func:`._tracking_drive.tracking_drive` on the tracking day."""
    return tracking_drive(area, camera=camera, duration_s=duration_s, rate_hz=rate_hz, motion=motion,
                          errors=errors, seed=seed, first_stamp_ns=_TRACK_START_NS)


def record_tracking_drive(path, *, floor: str = "parquet", plan: SurveyPlan | None = None,
                          floor_size_mm: float | None = None, seed: int = 0, duration_s: float = 60.0,
                          image_format: str = "jpeg", jpeg_quality: int = 90,
                          progress: bool = True) -> tuple[pathlib.Path, Drive]:
    """Record the tracking drive alone (role ``queries``) over the floor and area of the grid dataset
    of the same ``floor``, ``plan``, ``floor_size_mm`` and ``seed``: the drive a map of that dataset is
    tracked on."""
    from tqdm import tqdm

    truth, area = drive_floor(floor, plan=plan, floor_size_mm=floor_size_mm, seed=seed)
    drive = make_tracking_drive(area, seed=seed, duration_s=duration_s)
    with tqdm(total=len(drive.frames), unit="frame", desc="tracking drive", file=sys.stderr, leave=False,
              disable=not progress) as bar:
        written = write_drive(drive, truth, path, role="queries", seed=seed, stream=_TRACK_DAY,
                              image_format=image_format, jpeg_quality=jpeg_quality, progress=bar.update)
    return written, drive


def record_drive(out_dir, *, path: str = "serpentine", floor: str = "parquet", seed: int = 0,
                 plan: SurveyPlan | None = None, floor_size_mm: float | None = None, overlap: float = 0.5,
                 lane_spacing_mm: float = 200.0, length_m: float = 30.0, speed_m_s: float = 0.3,
                 odometry_scale_pct: float = 1.0, heading_walk_deg: float = 0.2, queries: int = DRIVE_QUERIES,
                 offmap: int = 100, scale_pct: float = 1.0, tracking_seconds: float = 0.0,
                 image_format: str = "jpeg", jpeg_quality: int = 90,
                 progress: bool = True) -> tuple[dict[str, pathlib.Path], Drive]:
    """Record a drive dataset from plain options (``record synthetic --path`` and the bench's recipes).

    The floor is the grid dataset's for the same ``floor``, ``seed``, ``plan``
    and ``floor_size_mm`` (:func:`drive_floor`); the drive covers its plan's
    footprint. Returns what :func:`record_drive_dataset` wrote, and the drive.
    """
    from tqdm import tqdm

    motion = Motion(speed_m_s=speed_m_s)
    errors = OdometryErrors(scale_error_pct=odometry_scale_pct, heading_walk_deg_per_sqrt_m=heading_walk_deg)
    truth, area = drive_floor(floor, plan=plan, floor_size_mm=floor_size_mm, seed=seed)
    drive = make_drive(path, area, seed=seed, overlap=overlap, lane_spacing_mm=lane_spacing_mm, length_m=length_m,
                       motion=motion, errors=errors)
    tracking = (make_tracking_drive(area, seed=seed, duration_s=tracking_seconds, motion=motion, errors=errors)
                if tracking_seconds else None)
    total = planned_drive_frames(drive, queries=queries, offmap=offmap, tracking=tracking)
    with tqdm(total=total, unit="frame", desc="synthetic", file=sys.stderr, leave=False,
              disable=not progress) as bar:
        written = record_drive_dataset(out_dir, drive, truth, seed=seed, queries=queries, offmap=offmap,
                                       scale_pct=scale_pct, tracking=tracking, image_format=image_format,
                                       jpeg_quality=jpeg_quality, progress=bar.update)
    return written, drive
