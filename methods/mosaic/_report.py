"""The report of a pair-graph mosaic: every pair's verdict and residual, the map's consistency, its scale.

Consistency is measured against what the survey says: the placements
against the recorded poses (and the true ones, when a synthetic survey
carries them), after the best common shift, and for a free path also after
the best rigid motion (its map is known up to the odometry's start). The
scale is checked by :mod:`._scale_check` on every pair the registration
matched (accepted and consistent with the solve, or rejected only for lying
far from its nominal offset);
its warning, if any, goes into ``warnings``, which ``groundmap map build`` prints.
"""

from __future__ import annotations

import math

import numpy as np

from ...datasets._session import Session
from ._acceptance import RegisteredPairs
from ._pose_graph import SolveResult
from ._scale_check import scale_check


def true_centres(survey: Session) -> np.ndarray | None:
    """Map-pixel centres from the survey's ``true_poses`` metadata (synthetic surveys), if any."""
    poses = survey.true_poses()
    return None if poses is None else poses[:, :2] * (1000.0 / survey.mm_per_px)


def _distances(dist: np.ndarray, mm_per_px: float) -> dict:
    rms = float(np.sqrt(np.mean(dist ** 2)))
    return {"rms_px": round(rms, 3), "max_px": round(float(dist.max()), 3),
            "rms_mm": round(rms * mm_per_px, 3), "max_mm": round(float(dist.max()) * mm_per_px, 3)}


def placement_error(placements: np.ndarray, reference: np.ndarray, mm_per_px: float) -> dict:
    """RMS and largest distance (px, mm) between placements and reference centres after the best common shift."""
    d = placements[:, :2] - reference
    d = d - d.mean(axis=0)
    return _distances(np.hypot(d[:, 0], d[:, 1]), mm_per_px)


def rigid_placement_error(placements: np.ndarray, reference: np.ndarray, mm_per_px: float) -> dict:
    """RMS and largest distance (px, mm) after the best rotation and shift of the placements onto
    the reference (least squares, Kabsch), and that rotation (``turn_deg``)."""
    p = placements[:, :2] - placements[:, :2].mean(axis=0)
    q = reference - reference.mean(axis=0)
    u, _, vt = np.linalg.svd(p.T @ q)
    d = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, d]) @ vt
    turn = math.degrees(math.atan2(rotation[0, 1], rotation[0, 0]))
    return {**_distances(np.hypot(*(p @ rotation - q).T), mm_per_px), "turn_deg": round(turn, 4)}


def pair_rows(registered: RegisteredPairs, solved: SolveResult) -> list[dict]:
    """One row per pair: nominal and measured offset, score, verdict (an accepted pair the solve
    rejects is an ``"outlier"``) and residual."""
    residual_of = iter(solved.residual_norms)
    inlier_of = iter(solved.inliers)
    rows = []
    for p, m, verdict in zip(registered.pairs, registered.matches, registered.verdicts):
        residual = None
        if not verdict:
            residual = float(next(residual_of))
            verdict = "" if next(inlier_of) else "outlier"
        rows.append({"a": p.a, "b": p.b, "kind": p.kind, "nominal": [round(p.nominal[0], 3), round(p.nominal[1], 3)],
                     **m.to_dict(), "accepted": not verdict, "rejected_by": verdict,
                     "residual_px": None if residual is None else round(residual, 3)})
    return rows


def consistency(rows: list[dict], placements: np.ndarray, used: list[int], centres: np.ndarray,
                truth: np.ndarray | None, mm_per_px: float) -> dict:
    """Counts by verdict, the accepted pairs' residuals, and the placements against the recorded
    (and true) centres of the frames in ``used``."""
    accepted = np.array([r["residual_px"] for r in rows if r["accepted"]], float)
    out = {
        "pairs": len(rows), "accepted": int(len(accepted)),
        "rejected": {why: sum(r["rejected_by"] == why for r in rows) for why in ("score", "edge", "deviation", "outlier")},
        "rms_residual_px": round(float(np.sqrt(np.mean(accepted ** 2))), 3) if len(accepted) else None,
        "max_residual_px": round(float(accepted.max()), 3) if len(accepted) else None,
        "vs_survey_poses": placement_error(placements[used], centres[used], mm_per_px),
    }
    if truth is not None:
        out["vs_true_poses"] = placement_error(placements[used], truth[used], mm_per_px)
    return out


def graph_report(registered: RegisteredPairs, solved: SolveResult, placements: np.ndarray, used: list[int],
                 centres: np.ndarray, survey: Session, *, tolerance_pct: float, rigid: bool = False) -> dict:
    """Pairs, nodes (for :func:`._pair_graph.save_pair_graph`), consistency, the scale check and its warnings.

    ``placements`` are every frame's (NaN rows for unused ones), ``centres`` the
    recorded ones in the same pixels; ``rigid`` adds the error against the true
    poses after the best rigid motion (a free path's map turns with its odometry's start).
    """
    rows = pair_rows(registered, solved)
    truth = true_centres(survey)
    report = {"pairs": rows,
              "nodes": [{"frame": int(i), "x": round(float(placements[i, 0]), 3),
                         "y": round(float(placements[i, 1]), 3)} for i in used],
              "consistency": consistency(rows, placements, used, centres, truth, survey.mm_per_px),
              "pair_threshold": registered.threshold.to_dict(), "solver": solved.report}
    if rigid and truth is not None:
        report["consistency"]["vs_true_poses_rigid"] = rigid_placement_error(placements[used], truth[used],
                                                                             survey.mm_per_px)
    matched = [(p, m) for p, m, r in zip(registered.pairs, registered.matches, rows)
               if r["rejected_by"] in ("", "deviation")]
    report["scale"], warning = scale_check([(m.dx, m.dy) for _, m in matched], [p.nominal for p, _ in matched],
                                           survey.mm_per_px, tolerance_pct=tolerance_pct)
    report["warnings"] = [warning] if warning else []
    return report
