"""Raw trial rows: estimates joined with their truth; stored per group, assembled per dataset.

One row per (method, crop, part, query) of each set. Columns that do not
apply are empty (NaN in pandas): the truth of off-map queries, and the
estimate and errors of trials the method did not locate. ``correct`` is not
stored in the group files; it is derived when assembling ``trials.csv`` from
``located`` and ``error_mm`` with the run's tolerance, so a new tolerance needs
no re-run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from groundmap.datasets.atomic import atomic_path
from groundmap.datasets.errors import UserError

from .matrix import OFFMAP_SET, Trial
from .truth import OFFMAP, cut_centres_floor, map_relative_truth

COLUMNS = ["dataset", "method", "set", "crop", "part", "split", "query",
           "true_x_px", "true_y_px", "est_x_px", "est_y_px", "est_yaw", "error_px", "error_mm",
           "true_x_m", "true_y_m", "est_x_m", "est_y_m", "floor_error_mm",
           "score", "confidence", "located", "correct", "locate_ms", "build_s"]
RAW_COLUMNS = [c for c in COLUMNS if c != "correct"]
FLOAT_FORMAT = "%.6g"


def trial_table(trials: tuple[Trial, ...], estimates: list[tuple], *, dataset: str, method: str,
                sets: dict, splits: dict, survey_poses: np.ndarray, gmap, build_s: float) -> pd.DataFrame:
    """Join a group's estimates with the truth of each trial.

    Parameters
    ----------
    trials : tuple of Trial
        The group's trials; ``estimates`` refer to them by index.
    estimates : list of tuple
        Rows ``(index, x_px, y_px, yaw, score, confidence, located, locate_ms)``
        from :func:`bench.worker.locate_chunk`, in any order.
    dataset, method : str
        Labels written into every row.
    sets : dict of str to Session
        The query sessions by set name (``queries``, ``offmap``).
    splits : dict of str to ndarray of str
        ``within``/``between`` of every query of each on-map set.
    survey_poses : ndarray, shape (N, 3)
        Where the survey frames really were (:func:`bench.truth.survey_true_poses`).
    gmap : GroundMap
        The group's map: placements, scale and the map→floor transform.
    build_s : float
        Seconds the map took to build.
    """
    est = pd.DataFrame(estimates, columns=["index", "est_x_px", "est_y_px", "est_yaw", "score",
                                           "confidence", "located", "locate_ms"]).sort_values("index")
    picked = [trials[i] for i in est["index"]]
    on_map = np.array([t.set != OFFMAP_SET for t in picked])
    points = np.full((len(picked), 2), np.nan)
    for set_name, session in sets.items():
        rows = [i for i, t in enumerate(picked) if t.set == set_name]
        if not rows or set_name == OFFMAP_SET:
            continue
        image_size = session.frames[0].image.shape[:2]
        poses = session.poses_array()[[picked[i].query for i in rows]]
        offsets = np.array([picked[i].cut.centre_offset(image_size) for i in rows])
        points[rows] = cut_centres_floor(poses, offsets, session.mm_per_px)
    true_px = map_relative_truth(points, survey_poses, gmap.placements, gmap.frame_size, gmap.mm_per_px)
    located = est["located"].to_numpy(bool)
    est_px = np.where(located[:, None], est[["est_x_px", "est_y_px"]].to_numpy(float), np.nan)
    to_floor = gmap.floor_transform()
    est_m = est_px @ to_floor[:, :2].T + to_floor[:, 2]
    error_px = np.hypot(*(est_px - true_px).T)
    table = pd.DataFrame({
        "dataset": dataset, "method": method,
        "set": [t.set for t in picked], "crop": [t.cut.crop for t in picked],
        "part": [t.cut.part for t in picked],
        "split": [splits[t.set][t.query] if on else OFFMAP for t, on in zip(picked, on_map)],
        "query": [t.query for t in picked],
        "true_x_px": true_px[:, 0], "true_y_px": true_px[:, 1],
        "est_x_px": est_px[:, 0], "est_y_px": est_px[:, 1],
        "est_yaw": np.where(located, est["est_yaw"], np.nan),
        "error_px": error_px, "error_mm": error_px * gmap.mm_per_px,
        "true_x_m": points[:, 0], "true_y_m": points[:, 1],
        "est_x_m": est_m[:, 0], "est_y_m": est_m[:, 1],
        "floor_error_mm": np.hypot(*(est_m - points).T) * 1000.0,
        "score": est["score"].to_numpy(float), "confidence": est["confidence"].to_numpy(float),
        "located": located, "locate_ms": est["locate_ms"].to_numpy(float), "build_s": float(build_s),
    })
    return table[RAW_COLUMNS]


def with_correct(table: pd.DataFrame, tolerance_mm: float) -> pd.DataFrame:
    """Add ``correct`` = located and map-relative error ≤ tolerance (False off the map)."""
    correct = table["located"].astype(bool) & (table["error_mm"] <= tolerance_mm).fillna(False)
    return table.assign(correct=correct.astype(bool))[COLUMNS]


def write_table(table: pd.DataFrame, path: Path) -> None:
    """Write a trial table as CSV, atomically."""
    with atomic_path(path) as tmp:
        table.to_csv(tmp, index=False, float_format=FLOAT_FORMAT)


def read_table(path: Path) -> pd.DataFrame:
    """Read a trial table written by :func:`write_table`."""
    try:
        table = pd.read_csv(path, dtype={"crop": str, "part": str, "split": str, "set": str,
                                         "method": str, "dataset": str})
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise UserError(f"{path}: not a readable trials table ({exc}); rerun with --force") from exc
    missing = [c for c in RAW_COLUMNS if c not in table.columns]
    if missing:
        raise UserError(f"{path}: trials table lacks column(s) {missing}; rerun with --force")
    table["located"] = table["located"].astype(bool)
    if "correct" in table.columns:
        table["correct"] = table["correct"].astype(bool)
    return table

