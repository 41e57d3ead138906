"""Raw trial rows: estimates joined with their truth; stored per group, assembled per dataset.

One row per (method, crop, part, query) of each set. The best place of every
query is kept whatever the method's verdict, so search (is the best place
right?) and decision (did the method keep it?) are measured apart. Columns
that do not apply are empty (NaN in pandas): the truth and errors of off-map
queries. The judged columns (``search_right``, ``correct``,
``truth_in_candidates``, ``copy``) are not stored in the group files; they are
derived when assembling ``trials.csv`` with the run's tolerance
(:func:`with_correct`), so a new tolerance needs no re-run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..datasets._atomic import atomic_path
from ..errors import UserError
from ._matrix import OFFMAP_SET, Trial
from ._truth import OFFMAP, cut_centres_floor, map_relative_truth, map_relative_yaw

COLUMNS = ["dataset", "method", "set", "crop", "part", "split", "query",
           "true_x_px", "true_y_px", "est_x_px", "est_y_px", "est_yaw", "true_yaw", "error_px", "error_mm",
           "true_x_m", "true_y_m", "est_x_m", "est_y_m", "floor_error_mm",
           "score", "confidence", "chance", "located", "verdict", "candidates", "candidate_error_mm",
           "search_right", "correct", "truth_in_candidates", "copy", "copy_ncc", "locate_ms", "decide_ms", "build_s"]
JUDGED = ("search_right", "correct", "truth_in_candidates", "copy", "copy_ncc")
RAW_COLUMNS = [c for c in COLUMNS if c not in JUDGED]
# Columns a trials file written before verdicts were stored lacks; read_table fills them in.
LATER_COLUMNS = ("chance", "verdict", "candidates", "candidate_error_mm")
# Written later still, each after the column named: a file without them reads them as unknown (NaN).
NEWER_COLUMNS = {"true_yaw": "est_yaw", "decide_ms": "locate_ms"}
ESTIMATE_FIELDS = ["index", "est_x_px", "est_y_px", "est_yaw", "score", "confidence", "chance", "verdict",
                   "candidates", "places", "decide_ms", "locate_ms"]
LOCATED = "located"
FLOAT_FORMAT = "%.6g"


def estimate_row(index: int, est, locate_ms: float, decide_ms: float = math.nan) -> tuple:
    """The row :func:`trial_table` reads from one ``Estimate``: its best place whatever the verdict,
    how many candidates it names (the best place alone when it lists none) and their map-pixel places;
    ``decide_ms`` is the part of ``locate_ms`` its located decision took (:mod:`methods.core._stopwatch`)."""
    places = ((float(est.x_px), float(est.y_px)),) + tuple((float(c.x_px), float(c.y_px)) for c in est.candidates)
    return (index, float(est.x_px), float(est.y_px), float(est.yaw), float(est.score), float(est.confidence),
            float(est.chance), str(est.verdict), max(len(est.candidates), 1), places, float(decide_ms),
            float(locate_ms))


#: The verdict of a trial whose locate raised or answered a place or score that is not a number.
ERROR = "error"


def error_row(index: int, locate_ms: float) -> tuple:
    """The :func:`estimate_row` of a trial the method failed on: no place, not located, verdict ``error``."""
    nan = math.nan
    return (index, nan, nan, nan, nan, nan, nan, ERROR, 1, (), nan, float(locate_ms))


def _nearest_candidate_px(places: pd.Series, truth_px: np.ndarray) -> np.ndarray:
    """Distance (map px) from each row's truth to the nearest of its candidate places."""
    out = np.full(len(places), np.nan)
    for i, (row, truth) in enumerate(zip(places, truth_px)):
        if len(row) and np.isfinite(truth).all():
            out[i] = float(np.hypot(*(np.asarray(row, float) - truth).T).min())
    return out


def _truth_points(picked: list[Trial], sets: dict) -> np.ndarray:
    """Floor position (m) of each on-map trial's cut centre and the picture's yaw; NaN for off-map trials."""
    points = np.full((len(picked), 3), np.nan)
    for set_name, session in sets.items():
        rows = [i for i, t in enumerate(picked) if t.set == set_name]
        if not rows or set_name == OFFMAP_SET:
            continue
        image_size = session.frames[0].image.shape[:2]
        poses = session.poses_array()[[picked[i].query for i in rows]]
        offsets = np.array([picked[i].cut.centre_offset(image_size) for i in rows])
        points[rows, :2] = cut_centres_floor(poses, offsets, session.mm_per_px)
        points[rows, 2] = poses[:, 2]
    return points


def trial_table(trials: tuple[Trial, ...], estimates: list[tuple], *, dataset: str, method: str,
                sets: dict, splits: dict, survey_poses: np.ndarray, gmap, build_s: float) -> pd.DataFrame:
    """Join a group's estimates with the truth of each trial.

    Parameters
    ----------
    trials : tuple of Trial
        The group's trials; ``estimates`` refer to them by index.
    estimates : list of tuple
        Rows of :func:`estimate_row` from :func:`bench._worker.locate_chunk`, in any order.
    dataset, method : str
        Labels written into every row.
    sets : dict of str to Session
        The query sessions by set name (``queries``, ``hard``, ``offmap``).
    splits : dict of str to ndarray of str
        ``within``/``between`` of every query of each on-map set.
    survey_poses : ndarray, shape (N, 3)
        Where the survey frames really were (:func:`bench._truth.survey_true_poses`).
    gmap : GroundMap
        The group's map: placements, scale and the map→floor transform.
    build_s : float
        Seconds the map took to build.
    """
    est = pd.DataFrame(estimates, columns=ESTIMATE_FIELDS).sort_values("index")
    picked = [trials[i] for i in est["index"]]
    on_map = np.array([t.set != OFFMAP_SET for t in picked], bool)
    truth = _truth_points(picked, sets)
    points = truth[:, :2]
    true_px = map_relative_truth(points, survey_poses, gmap.placements, gmap.frame_size, gmap.mm_per_px)
    true_yaw = map_relative_yaw(points, truth[:, 2], survey_poses, gmap.placements, gmap.frame_size,
                                gmap.mm_per_px)
    est_px = est[["est_x_px", "est_y_px"]].to_numpy(float)
    to_floor = gmap.floor_transform()
    est_m = est_px @ to_floor[:, :2].T + to_floor[:, 2]
    error_px = np.hypot(*(est_px - true_px).T)
    verdict = est["verdict"].to_numpy(str)
    table = pd.DataFrame({
        "dataset": dataset, "method": method,
        "set": [t.set for t in picked], "crop": [t.cut.crop for t in picked],
        "part": [t.cut.part for t in picked],
        "split": [splits[t.set][t.query] if on else OFFMAP for t, on in zip(picked, on_map)],
        "query": [t.query for t in picked],
        "true_x_px": true_px[:, 0], "true_y_px": true_px[:, 1],
        "est_x_px": est_px[:, 0], "est_y_px": est_px[:, 1], "est_yaw": est["est_yaw"].to_numpy(float),
        "true_yaw": true_yaw, "error_px": error_px, "error_mm": error_px * gmap.mm_per_px,
        "true_x_m": points[:, 0], "true_y_m": points[:, 1],
        "est_x_m": est_m[:, 0], "est_y_m": est_m[:, 1],
        "floor_error_mm": np.hypot(*(est_m - points).T) * 1000.0,
        "score": est["score"].to_numpy(float), "confidence": est["confidence"].to_numpy(float),
        "chance": est["chance"].to_numpy(float), "located": verdict == LOCATED, "verdict": verdict,
        "candidates": est["candidates"].to_numpy(int),
        "candidate_error_mm": _nearest_candidate_px(est["places"], true_px) * gmap.mm_per_px,
        "locate_ms": est["locate_ms"].to_numpy(float), "decide_ms": est["decide_ms"].to_numpy(float),
        "build_s": float(build_s),
    })
    return table[RAW_COLUMNS]


def with_correct(table: pd.DataFrame, tolerance_mm: float, copies: pd.DataFrame | None = None) -> pd.DataFrame:
    """Add the judged columns with the run's tolerance.

    - ``search_right``: the best place lies within ``tolerance_mm`` of the
      map-relative truth, whatever the verdict (False off the map);
    - ``correct``: ``located`` and ``search_right``;
    - ``truth_in_candidates``: a candidate place (the best place when the
      method lists none) lies within the tolerance;
    - ``copy``, ``copy_ncc``: from ``copies`` (:func:`bench._copies.offmap_copies`,
      rows ``set, query, crop, copy, copy_ncc``): an off-map view whose floor
      texture also lies inside the map. False / NaN where not given.
    """
    right = (table["error_mm"] <= tolerance_mm).fillna(False).astype(bool)
    located = table["located"].astype(bool)
    among = (table["candidate_error_mm"] <= tolerance_mm).fillna(False).astype(bool)
    table = table.assign(search_right=right, correct=located & right, truth_in_candidates=among)
    table = table.drop(columns=["copy", "copy_ncc"], errors="ignore")
    if copies is not None and len(copies):
        keys = ["set", "query", "crop"]
        table = table.merge(copies[keys + ["copy", "copy_ncc"]], on=keys, how="left", sort=False)
    else:
        table = table.assign(copy=False, copy_ncc=np.nan)
    table["copy"] = table["copy"].astype("boolean").fillna(False).astype(bool)
    return table[COLUMNS]


def write_table(table: pd.DataFrame, path: Path) -> None:
    """Write a trial table as CSV, atomically."""
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, float_format=FLOAT_FORMAT)


def migrate(table: pd.DataFrame) -> pd.DataFrame:
    """A trials table written before verdicts were stored, in today's columns.

    Such a table held no estimate for unlocated trials, so their verdict
    becomes ``not_found``, their best place stays unknown (``search_right``
    False, so it equals ``correct``) and the located place is the only candidate.
    """
    if all(c in table.columns for c in LATER_COLUMNS):
        return table
    located = table["located"].astype(bool)
    table = table.assign(chance=np.nan, verdict=np.where(located, LOCATED, "not_found"),
                         candidates=located.astype(int), candidate_error_mm=table["error_mm"].where(located))
    if "correct" in table.columns:
        correct = table["correct"].astype(bool)
        table = table.assign(search_right=correct, truth_in_candidates=correct, copy=False, copy_ncc=np.nan)
        return table[COLUMNS]
    return table


def read_table(path: Path) -> pd.DataFrame:
    """Read a trial table written by :func:`write_table`; one written before verdicts were stored
    is migrated (:func:`migrate`)."""
    try:
        table = pd.read_csv(path, dtype={"crop": str, "part": str, "split": str, "set": str,
                                         "method": str, "dataset": str, "verdict": str})
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise UserError(f"{path}: not a readable trials table ({exc}); rerun with --force") from exc
    if {"located", "error_mm"} <= set(table.columns):
        table["located"] = table["located"].astype(bool)
        for column, after in NEWER_COLUMNS.items():
            if column not in table.columns and after in table.columns:
                table.insert(table.columns.get_loc(after) + 1, column, np.nan)
        table = migrate(table)
    missing = [c for c in RAW_COLUMNS if c not in table.columns]
    if missing:
        raise UserError(f"{path}: trials table lacks column(s) {missing}; rerun with --force")
    for column in ("search_right", "correct", "truth_in_candidates", "copy"):
        if column in table.columns:
            table[column] = table[column].astype(bool)
    return table
