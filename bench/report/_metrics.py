"""The report's figures that a run's summary does not hold, computed from its ``trials.csv``.

Definitions as in :mod:`bench._tables`: a query is within e mm when it was
located and its map-relative error is at most e (a declined query never
is); shares are % of the cell's on-map queries, full crops. Precision and
recall are swept as :func:`bench._suite_plots.precision_recall` sweeps them.
Every share is rounded to two decimals, as the summaries are.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .._crops import FULL
from .._matrix import HARD_SET, OFFMAP_SET, QUERIES
from .._outcomes import outcomes
from .._suite_plots import pareto_front, precision_recall
from ._runs import Floor

#: The thresholds of the threshold table, mm and degrees.
THRESHOLDS_MM = (1.0, 5.0, 10.0)
THRESHOLDS_DEG = (1.0, 3.0)
#: The cumulative error curve's abscissae: 0.1 to 100 mm, evenly on a log axis.
CURVE_MM = np.round(np.logspace(-1, 2, 61), 4)
#: The on-map sets as the suite names them.
SET_NAMES = {QUERIES: "normal", HARD_SET: "hard"}


def pct(flags) -> float | None:
    """% of true ``flags`` (two decimals), None for none."""
    flags = np.asarray(flags, bool)
    return None if flags.size == 0 else round(100.0 * float(flags.mean()), 2)


def on_map(rows: pd.DataFrame) -> pd.DataFrame:
    """The on-map rows of full crops (both on-map sets)."""
    return rows[(rows["set"] != OFFMAP_SET) & (rows["part"] == FULL)]


def within(rows: pd.DataFrame, mm: float) -> np.ndarray:
    """Which rows were located within ``mm`` of the truth."""
    return rows["located"].astype(bool).to_numpy() & (rows["error_mm"].to_numpy(float) <= mm)


def has_yaw_truth(rows: pd.DataFrame) -> bool:
    """Whether the trials hold each query's true heading in the map (runs before it was recorded do not)."""
    return "true_yaw" in rows.columns and bool(rows["true_yaw"].notna().any())


def yaw_error_deg(rows: pd.DataFrame) -> np.ndarray:
    """|estimated − true heading in the map| of each row, degrees in [0, 180]."""
    turn = rows["est_yaw"].to_numpy(float) - rows["true_yaw"].to_numpy(float)
    return np.degrees(np.abs(np.angle(np.exp(1j * turn))))


def threshold_row(rows: pd.DataFrame) -> dict:
    """% of on-map ``rows`` within each of :data:`THRESHOLDS_MM` and, where the trials hold the true
    heading, within the largest of them and each of :data:`THRESHOLDS_DEG` together (a right place
    with a wrong heading is not a right pose; a declined query is within nothing)."""
    out = {f"{mm:g} mm": pct(within(rows, mm)) for mm in THRESHOLDS_MM}
    if has_yaw_truth(rows):
        placed = within(rows, max(THRESHOLDS_MM))
        out |= {f"{max(THRESHOLDS_MM):g} mm and {deg:g}°": pct(placed & (yaw_error_deg(rows) <= deg))
                for deg in THRESHOLDS_DEG}
    return out


def error_curve(floor: Floor, crops: list[str] | None = None) -> list[dict]:
    """The cumulative error curve of every method and crop (or of ``crops``): ``{method, crop, mm, pct}``
    rows."""
    out = []
    for method in floor.methods:
        for crop in crops or floor.crops:
            mine = on_map(floor.cell(method, crop))
            if len(mine):
                out += [{"method": method, "crop": crop, "mm": float(mm), "pct": pct(within(mine, mm))}
                        for mm in CURVE_MM]
    return out


def pr_curve(floor: Floor, crop: str, points: int = 120) -> tuple[list, list]:
    """Precision–recall of each method at ``crop`` (every answer swept; copies left out): the curve
    (at most ``points`` per method, the ends kept) and each method's own operating point, in %."""
    curve, marks = [], []
    for method in floor.methods:
        mine = floor.cell(method, crop)
        mine = mine[mine["part"] == FULL]
        if not len(mine):
            continue
        recall, precision, point = precision_recall(mine)
        keep = np.unique(np.linspace(0, len(recall) - 1, min(points, len(recall))).astype(int))
        curve += [{"method": method, "recall": round(100 * float(recall[k]), 2),
                   "precision": round(100 * float(precision[k]), 2)} for k in keep]
        marks.append({"method": method, "recall": round(100 * point[0], 2), "precision": round(100 * point[1], 2)})
    return curve, marks


def accuracy_ms(floor: Floor) -> list[dict]:
    """% correct (on-map, full crops) against the median ms per locate, a row per method and crop, each
    marked whether it lies on its method's Pareto front."""
    out = []
    for method in floor.methods:
        mine = [(crop, on_map(floor.cell(method, crop))) for crop in floor.crops]
        mine = [(crop, c) for crop, c in mine if len(c)]
        if not mine:
            continue
        points = np.array([[float(c["locate_ms"].median()), pct(c["correct"])] for _, c in mine])
        front = set(pareto_front(points).tolist())
        out += [{"method": method, "crop": crop, "ms": round(points[k, 0], 3), "correct": points[k, 1],
                 "front": k in front} for k, (crop, _) in enumerate(mine)]
    return out


def set_correct(rows: pd.DataFrame, set_key: str) -> float | None:
    """% correct of one on-map set of one cell (the suite's tables in the form of Table 5.1)."""
    return pct(rows.loc[(rows["set"] == set_key) & (rows["part"] == FULL), "correct"])


def cell_outcomes(rows: pd.DataFrame) -> dict | None:
    """Search and decision apart (:func:`bench._outcomes.outcomes`) of one cell's on-map queries."""
    rows = on_map(rows)
    return outcomes(rows) if len(rows) else None


def _median(values: pd.Series) -> float | None:
    values = values.dropna()
    return round(float(values.median()), 3) if len(values) else None


def cost(rows: pd.DataFrame) -> dict:
    """Locate ms (median, p95) of one cell's on-map queries, the medians of its two stages (search and
    the located decision; None for a run that did not time them) and its map's build seconds."""
    mine = on_map(rows)
    ms = mine["locate_ms"].dropna()
    decide = mine["decide_ms"] if "decide_ms" in mine.columns else pd.Series(dtype=float)
    return {"locate_ms_median": _median(ms),
            "locate_ms_p95": round(float(ms.quantile(0.95)), 3) if len(ms) else None,
            "search_ms_median": _median(mine["locate_ms"] - decide) if len(decide) else None,
            "decide_ms_median": _median(decide), "build_s": _median(rows["build_s"])}
