"""What is true about each query: where its cut lies on the floor, in the map, and its split.

Map-relative truth
    The thesis judged a match on the map: a test image is correct when it
    lands where the map shows its floor, even if the mosaic drifted. So the
    floor position of a cut's centre is carried into map pixels through the
    survey frames around it: each survey frame ``j`` that saw the point
    carries it by its own local transform
    ``placement_j + R(yaw_map_j − yaw_j)·(floor − pose_j)/s``, weighted by how
    deep inside frame ``j`` the point lies. Mosaic drift then does not count
    against localization.

    That transform needs where each survey frame *really* was. A survey's
    recorded poses are nominal (odometry), a few mm off; when the survey
    carries ``true_poses`` in its metadata (synthetic data does) those are
    used, else the recorded poses.

Split
    A query whose centre is nearer a midline between two survey columns than
    a column centre is ``between`` columns, otherwise ``within``; derived from
    the survey's column geometry so that foreign sessions work too.
"""

from __future__ import annotations

import numpy as np

from ..datasets._plan import grid_plan
from ..datasets._session import Session
from ..errors import UserError

WITHIN, BETWEEN, OFFMAP = "within", "between", "offmap"


def rotate(vectors: np.ndarray, angles: np.ndarray | float) -> np.ndarray:
    """Rotate 2-vectors (N, 2) by ``angles`` (N,) or a scalar, counter-clockwise in (x, y)."""
    vectors = np.asarray(vectors, float)
    c, s = np.cos(angles), np.sin(angles)
    return np.stack([c * vectors[..., 0] - s * vectors[..., 1],
                     s * vectors[..., 0] + c * vectors[..., 1]], axis=-1)


def cut_centres_floor(poses: np.ndarray, offsets_px: np.ndarray, mm_per_px: float) -> np.ndarray:
    """Floor position (m) of cut centres.

    Parameters
    ----------
    poses : ndarray, shape (N, 3)
        ``x_m, y_m, yaw`` of the query images (their centres).
    offsets_px : ndarray, shape (N, 2) or (2,)
        Cut centre minus image centre, image pixels ``(du, dv)``.
    mm_per_px : float
        Scale of the query images.
    """
    poses = np.asarray(poses, float)
    offsets = np.broadcast_to(np.asarray(offsets_px, float), (len(poses), 2))
    return poses[:, :2] + rotate(offsets, poses[:, 2]) * (mm_per_px / 1000.0)


def survey_true_poses(survey: Session) -> tuple[np.ndarray, str]:
    """Where the survey frames really were, and which source said so.

    Returns
    -------
    poses : ndarray, shape (N, 3)
        From the metadata ``true_poses`` when present, else the recorded poses.
    source : str
        ``"true_poses"`` or ``"recorded"``.
    """
    poses = survey.true_poses()
    return (survey.poses_array(), "recorded") if poses is None else (poses, "true_poses")


def _frame_weights(points: np.ndarray, survey_poses: np.ndarray, placements: np.ndarray,
                   frame_size: tuple[int, int], mm_per_px: float):
    """How much each usable survey frame speaks for each finite point: its depth inside the frame
    (the nearest frame's centre for a point none saw). Returns the finite-point mask, the points
    in floor pixels from each frame's centre, the weights, the frames' poses and placements."""
    usable = np.isfinite(placements).all(axis=1) & np.isfinite(survey_poses).all(axis=1)
    if not usable.any():
        raise UserError("map has no survey frame with both a placement and a pose; "
                        "cannot carry query truth into the map")
    poses, places = np.asarray(survey_poses, float)[usable], np.asarray(placements, float)[usable]
    ok = np.isfinite(points).all(axis=1)
    rel = (points[ok, None, :] - poses[None, :, :2]) / (mm_per_px / 1000.0)      # (n, m, 2) floor px
    in_frame = rotate(rel, -poses[:, 2])                                        # frame axes (u, v)
    height, width = frame_size
    depth = np.minimum((width - 1) / 2 - np.abs(in_frame[..., 0]), (height - 1) / 2 - np.abs(in_frame[..., 1]))
    weights = np.clip(depth, 0.0, None)
    unseen = weights.sum(axis=1) == 0
    nearest = np.hypot(rel[unseen, :, 0], rel[unseen, :, 1]).argmin(axis=1)
    weights[np.flatnonzero(unseen), nearest] = 1.0
    return ok, rel, weights / weights.sum(axis=1, keepdims=True), poses, places


def map_relative_truth(points_m: np.ndarray, survey_poses: np.ndarray, placements: np.ndarray,
                       frame_size: tuple[int, int], mm_per_px: float) -> np.ndarray:
    """Map pixels where the map shows the floor points ``points_m``.

    Each survey frame ``j`` that saw a point carries it into the map by its
    own transform ``placement_j + R(yaw_map_j − yaw_j)·(floor − pose_j)/s``;
    the results are averaged with weights that grow with the point's depth
    inside the frame (pixels to the nearest frame border), as a mosaic shows
    a point mostly from the frames it lies well inside. A point no frame saw
    is carried by the frame with the nearest centre.

    Parameters
    ----------
    points_m : ndarray, shape (N, 2)
        Floor positions (m).
    survey_poses : ndarray, shape (M, 3)
        Where each survey frame's centre really was (``x_m, y_m, yaw``).
    placements : ndarray, shape (M, 3)
        ``GroundMap.placements``: map-pixel centre and map yaw of each frame;
        NaN rows (frames the mosaic left out) are ignored.
    frame_size : (int, int)
        ``(H, W)`` of the survey frames.
    mm_per_px : float
        Scale of the map.

    Returns
    -------
    ndarray, shape (N, 2)
        ``(x_px, y_px)``; NaN for rows of ``points_m`` that are NaN.
    """
    points = np.asarray(points_m, float).reshape(-1, 2)
    out = np.full_like(points, np.nan)
    ok, rel, weights, poses, places = _frame_weights(points, survey_poses, placements, frame_size, mm_per_px)
    local = places[None, :, :2] + rotate(rel, places[:, 2] - poses[:, 2])
    out[ok] = (local * weights[..., None]).sum(axis=1)
    return out


def map_relative_yaw(points_m: np.ndarray, yaws: np.ndarray, survey_poses: np.ndarray, placements: np.ndarray,
                     frame_size: tuple[int, int], mm_per_px: float) -> np.ndarray:
    """The heading (rad, in (−π, π]) the map shows for a picture at ``points_m`` turned ``yaws`` on the
    floor: each survey frame that saw the point turns it by its own ``yaw_map_j − yaw_j``, weighted as
    :func:`map_relative_truth` weights them (a circular mean). NaN where the point or yaw is NaN."""
    points = np.asarray(points_m, float).reshape(-1, 2)
    out = np.full(len(points), np.nan)
    ok, _, weights, poses, places = _frame_weights(points, survey_poses, placements, frame_size, mm_per_px)
    turn = places[:, 2] - poses[:, 2]
    mean_turn = np.arctan2((weights * np.sin(turn)).sum(axis=1), (weights * np.cos(turn)).sum(axis=1))
    out[ok] = np.angle(np.exp(1j * (np.asarray(yaws, float).reshape(-1)[ok] + mean_turn)))
    return out


def split_of(x_m: np.ndarray, column_centres_m: np.ndarray) -> np.ndarray:
    """``within`` / ``between`` for floor x positions, from the survey's column centres.

    A position nearer a midline between two neighbouring columns than any
    column centre is ``between``. With one column everything is ``within``.
    """
    x = np.asarray(x_m, float)
    centres = np.sort(np.asarray(column_centres_m, float))
    to_centre = np.abs(x[:, None] - centres[None, :]).min(axis=1)
    if len(centres) < 2:
        return np.full(len(x), WITHIN, dtype=object)
    midlines = (centres[:-1] + centres[1:]) / 2
    to_midline = np.abs(x[:, None] - midlines[None, :]).min(axis=1)
    return np.where(to_midline < to_centre, BETWEEN, WITHIN).astype(object)


def query_splits(survey: Session, query_poses: np.ndarray) -> np.ndarray:
    """Split of each query (by its image centre): within or between the survey's columns, or, for a
    free path (:func:`datasets._plan.grid_plan` is None), on a lane or between lanes: nearer the
    centre line of a lane (``meta["lanes"]``, floor y) than a midline between two. A free path
    without lanes has every query ``within``."""
    poses = np.asarray(query_poses, float)
    plan = grid_plan(survey)
    if plan is not None:
        return split_of(poses[:, 0], plan.column_centres_m())
    lanes = [float(lane["y_m"]) for lane in survey.meta.get("lanes") or []]
    return split_of(poses[:, 1], np.array(lanes)) if lanes else np.full(len(poses), WITHIN, dtype=object)
