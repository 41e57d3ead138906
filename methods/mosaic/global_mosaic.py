"""Globally consistent mosaicing over the pair graph (beyond the thesis, Section 5.2.1).

The thesis chains each frame to the one before, so seam errors add up along
a column and between columns. Here, as in ASHLAR's tile aligner, the mosaic
is built in named stages:

1. ``overlapping_pairs`` — every pair of frames whose nominal footprints
   overlap well: along columns, across columns and diagonally;
2. ``null_pairs`` + ``calibrate`` — frames known NOT to overlap, registered
   at a real neighbour's nominal offset, give the score a false match
   reaches; the pair threshold sits at a chosen false-match rate;
3. ``register_pairs`` — each overlapping pair registered with the method's
   own features and score around its nominal offset;
4. ``accept`` — a pair counts when its score passes the threshold, its peak
   is inside the search window and it lies near its nominal offset;
5. ``solve_placements`` — all placements at once by robust least squares,
   anchored weakly to the recorded poses (:mod:`methods.mosaic.pose_graph`);
6. compose — gray and features feathered (weights falling to 0 at frame
   borders, so seams carry no false texture), every frame at its sub-pixel
   placement.

The report holds every pair (nominal and measured offset, score, verdict,
residual), the thresholds, and the map's consistency: pair residuals and the
placement error against the recorded survey poses (and the true ones, when a
synthetic survey carries them). :func:`save_pair_graph` draws it.
"""

from __future__ import annotations

import json
from typing import Callable

import numpy as np

from groundmap.datasets.atomic import atomic_path
from groundmap.datasets.errors import UserError, cut_short
from groundmap.datasets.plan import SurveyPlan, grid_plan
from groundmap.datasets.session import Session

from groundmap.methods.locate.calibration import calibrate
from groundmap.methods.core.features import to_gray
from .compose import MosaicResult, shift_to_canvas
from .compose_tiles import compose_map
from .frame_stream import Prepared, PreparedFrames, register_streamed
from .free_path import mosaic_free_path
from .sequential import survey_layout
from .pair_registration import register_pair
from .pose_graph import solve_placements
from .survey_pairs import Pair, nominal_centres, null_pairs, overlapping_pairs

FeatureFn = Callable[[np.ndarray], np.ndarray]


def interior_mask(frame_size: tuple[int, int], border_px: int) -> np.ndarray:
    """Frame pixels at least ``border_px`` from the border.

    Filtered features (orientation tensor, LoG) are distorted near the frame
    border, where the filters reach past it; seams lie exactly there, and
    matching the distorted band biased pair offsets by 0.2 px per seam
    (1 px and more on narrow seams) in our tests. Masking a few pixels
    removes the bias.
    """
    h, w = frame_size
    if not 0 <= 2 * border_px < min(h, w):
        raise UserError(f"border_px={border_px}: need 0 <= border < half the frame size {frame_size}")
    mask = np.zeros(frame_size, bool)
    mask[border_px:h - border_px, border_px:w - border_px] = True
    return mask


def accept(pair: Pair, match, threshold: float, max_deviation: float) -> str:
    """Why a registered pair is rejected, or ``""`` when it is accepted."""
    if not match.score > threshold:
        return "score"
    if match.at_edge:
        return "edge"
    if np.hypot(match.dx - pair.nominal[0], match.dy - pair.nominal[1]) > max_deviation * pair.search_px:
        return "deviation"
    return ""


def _true_centres(survey: Session) -> np.ndarray | None:
    """Map-pixel centres from the survey's ``true_poses`` metadata (synthetic surveys), if any."""
    raw = survey.meta.get("true_poses")
    if raw is None or (isinstance(raw, str) and not raw.strip()):
        return None
    try:
        poses = np.asarray(json.loads(raw) if isinstance(raw, str) else raw, float)
    except (ValueError, TypeError) as exc:
        raise UserError(f"survey metadata true_poses: not a list of [x, y, yaw] ({exc})") from exc
    if poses.ndim == 2 and len(poses) > len(survey):
        raise UserError(cut_short("the survey", len(survey), len(poses)))
    if poses.ndim != 2 or poses.shape[1] < 2 or len(poses) != len(survey):
        raise UserError(f"survey metadata true_poses: expected {len(survey)} rows of [x, y, yaw], "
                        f"got shape {poses.shape}")
    return poses[:, :2] * (1000.0 / survey.mm_per_px)


def placement_error(placements: np.ndarray, reference: np.ndarray, mm_per_px: float) -> dict:
    """RMS and largest distance (px, mm) between placements and reference centres after the best common shift."""
    d = placements[:, :2] - reference
    d = d - d.mean(axis=0)
    dist = np.hypot(d[:, 0], d[:, 1])
    rms = float(np.sqrt(np.mean(dist ** 2)))
    return {"rms_px": round(rms, 3), "max_px": round(float(dist.max()), 3),
            "rms_mm": round(rms * mm_per_px, 3), "max_mm": round(float(dist.max()) * mm_per_px, 3)}


def mosaic_global(survey: Session, features: FeatureFn, *, plan: SurveyPlan | None = None,
                  every_other: bool = False, stop_search_px: int = 16, column_search_px: int = 24,
                  min_overlap: float = 0.5, score: str = "schwartz", min_pair_overlap: float = 0.1,
                  false_match_rate: float = 0.01, null_samples: int = 200, max_deviation: float = 0.75,
                  border_px: int = 4, rotation: bool = True, loss: str = "huber",
                  prior_weight: float = 1e-3, seed: int = 0,
                  register: Callable = register_pair) -> MosaicResult:
    """Mosaic a survey by registering every overlapping pair and solving all placements at once.

    Parameters
    ----------
    survey : Session
        Survey frames; needs ``mm_per_px``. Recorded poses (when every frame
        has one) give the nominal offsets and the weak prior, else the plan.
        A free path (no grid: :func:`datasets.plan.grid_plan` is None, and no
        ``plan`` given) is mosaiced by :func:`.free_path.mosaic_free_path`,
        ``stop_search_px`` its base search.
    features : callable
        ``features(gray) -> ndarray``: the method's feature image of a frame.
    plan : SurveyPlan, optional
        Survey grid; default :func:`datasets.plan.plan_of`.
    every_other : bool
        Use stops 0, 2, 4, … only (the thesis's "9 boundaries").
    stop_search_px, column_search_px : int
        Search half-width for pairs in one column, and for pairs across columns.
    min_overlap : float
        Smallest common area a pair match may use, as a fraction of the nominal one.
    score : str
        Pair score passed to ``register`` (``"schwartz"`` or ``"phase"``).
    min_pair_overlap : float
        Besides successive stops, frames whose nominal footprints share at
        least this fraction of a frame are registered; narrower seams match
        poorly (see :func:`overlapping_pairs`).
    false_match_rate : float
        Fraction of non-overlapping pairs allowed to pass the score threshold.
    null_samples : int
        Number of non-overlapping registrations that set the threshold.
    max_deviation : float
        A pair is rejected when its offset lies farther than this fraction of
        its search half-width from the nominal offset.
    border_px : int
        Band at each frame border left out of pair matching
        (:func:`interior_mask`).
    rotation : bool
        Also solve a small yaw per frame from the pair offsets.
    loss : {"huber", "cauchy"}
        Robust loss of the placement solve.
    prior_weight : float
        Weight of the recorded poses relative to one pair.
    seed : int
        Seed of the null-pair draw.
    register : callable
        Pair registration with the signature of
        :func:`methods.mosaic.pair_registration.register_pair`.

    Returns
    -------
    MosaicResult
        Placements (NaN rows for unused frames), feathered feature and gray
        mosaics, and the report described in the module docstring.
    """
    if plan is None and grid_plan(survey) is None:
        return mosaic_free_path(survey, features, min_overlap=min_overlap, score=score,
                                min_pair_overlap=min_pair_overlap, false_match_rate=false_match_rate,
                                null_samples=null_samples, max_deviation=max_deviation, border_px=border_px,
                                loss=loss, prior_weight=prior_weight, seed=seed, base_search_px=stop_search_px,
                                register=register)
    plan, columns, used, frame_size = survey_layout(survey, plan, every_other)
    centres, nominal_source = nominal_centres(survey, plan)

    mask = interior_mask(frame_size, border_px)
    frames = PreparedFrames(lambda i: Prepared(features(to_gray(survey.frames[i].image)), mask))
    pairs = overlapping_pairs(centres, columns, plan, frame_size, min_pair_overlap=min_pair_overlap,
                              stop_search_px=stop_search_px, column_search_px=column_search_px)
    nulls = null_pairs(centres, used, pairs, plan, frame_size, null_samples, seed=seed)
    options = {"score": score, "min_overlap": min_overlap}
    null_matches = register_streamed(nulls, frames, register, options, desc="null pairs")
    try:
        pair_threshold = calibrate([m.score for m in null_matches], false_match_rate)
    except UserError as exc:
        raise UserError(f"global mosaic: survey too small to calibrate the pair threshold ({exc}); "
                        "use mosaic='sequential' for it") from exc
    matches = register_streamed(pairs, frames, register, options, desc="pairs")
    verdicts = [accept(p, m, pair_threshold.threshold, max_deviation) for p, m in zip(pairs, matches)]

    index = {frame: k for k, frame in enumerate(used)}
    rows = [(index[p.a], index[p.b], m.dx, m.dy, max(m.overlap_px, 1) / float(np.prod(frame_size)))
            for p, m, v in zip(pairs, matches, verdicts) if not v]
    recorded_yaw = np.nan_to_num(survey.poses_array()[used, 2]) if nominal_source == "recorded" else 0.0
    prior = np.column_stack([centres[used], np.broadcast_to(recorded_yaw, len(used))])
    solved = solve_placements(len(used), np.array(rows, float).reshape(-1, 5), prior=prior,
                              prior_weight=prior_weight, rotation=rotation, loss=loss)

    placements = np.full((len(survey), 3), np.nan)
    placements[used] = solved.placements
    placements, shape = shift_to_canvas(placements, frame_size)

    def layers(i):
        gray = to_gray(survey.frames[i].image)
        return [features(gray), gray], None

    feature_mosaic, gray_mosaic = compose_map(used, layers, placements[used], shape, frame_size=frame_size)

    report = _report(pairs, matches, verdicts, solved, placements, used, centres, _true_centres(survey),
                     survey.mm_per_px)
    report.update({"strategy": "global", "score": score, "every_other": every_other,
                   "nominal_source": nominal_source, "stop_search_px": stop_search_px,
                   "column_search_px": column_search_px, "border_px": border_px, "pair_threshold": pair_threshold.to_dict(),
                   "solver": solved.report})
    return MosaicResult(placements=placements, features=feature_mosaic, gray=gray_mosaic, report=report)


def _report(pairs, matches, verdicts, solved, placements, used, centres, true_centres, mm_per_px) -> dict:
    """Per-pair verdicts and residuals, nodes for the graph picture, and the map's consistency."""
    residual_of = iter(solved.residual_norms)
    inlier_of = iter(solved.inliers)
    pair_rows = []
    for p, m, verdict in zip(pairs, matches, verdicts):
        residual = None
        if not verdict:
            residual = float(next(residual_of))
            verdict = "" if next(inlier_of) else "outlier"
        pair_rows.append({"a": p.a, "b": p.b, "kind": p.kind,
                          "nominal": [round(p.nominal[0], 3), round(p.nominal[1], 3)],
                          **m.to_dict(), "accepted": not verdict, "rejected_by": verdict,
                          "residual_px": None if residual is None else round(residual, 3)})
    accepted = np.array([r["residual_px"] for r in pair_rows if r["accepted"]], float)
    consistency = {
        "pairs": len(pair_rows), "accepted": int(len(accepted)),
        "rejected": {why: sum(r["rejected_by"] == why for r in pair_rows)
                     for why in ("score", "edge", "deviation", "outlier")},
        "rms_residual_px": round(float(np.sqrt(np.mean(accepted ** 2))), 3) if len(accepted) else None,
        "max_residual_px": round(float(accepted.max()), 3) if len(accepted) else None,
        "vs_survey_poses": placement_error(placements[used], centres[used], mm_per_px),
    }
    if true_centres is not None:
        consistency["vs_true_poses"] = placement_error(placements[used], true_centres[used], mm_per_px)
    nodes = [{"frame": int(i), "x": round(float(placements[i, 0]), 3), "y": round(float(placements[i, 1]), 3)}
             for i in used]
    return {"pairs": pair_rows, "nodes": nodes, "consistency": consistency}


def save_pair_graph(report: dict, path) -> None:
    """Draw the pair graph of a global mosaic report as a PNG.

    Nodes sit at the frame placements (map pixels, y down); accepted pairs
    are solid lines coloured by their residual, rejected pairs dashed grey
    (failed the threshold, edge or deviation test) or dashed red (outliers
    of the placement solve).

    Parameters
    ----------
    report : dict
        ``MosaicResult.report`` of :func:`mosaic_global` (or a map's
        ``meta["mosaic"]``).
    path : path-like
        Output PNG, written atomically.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    if report.get("strategy") != "global":
        raise UserError("pair graph: the map was not built with mosaic='global'; rebuild it with that config")
    xy = {n["frame"]: (n["x"], n["y"]) for n in report["nodes"]}
    accepted = [r for r in report["pairs"] if r["accepted"]]
    rejected = [r for r in report["pairs"] if not r["accepted"]]
    fig, ax = plt.subplots(figsize=(7, 7))
    residuals = np.array([r["residual_px"] for r in accepted], float)
    if accepted:
        lines = LineCollection([[xy[r["a"]], xy[r["b"]]] for r in accepted], cmap="viridis", linewidths=2,
                               array=residuals)
        lines.set_clim(0.0, max(1.0, float(residuals.max())))
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, shrink=0.7, label="pair residual (px)")
    for r in rejected:
        (xa, ya), (xb, yb) = xy[r["a"]], xy[r["b"]]
        ax.plot([xa, xb], [ya, yb], "--", color="tab:red" if r["rejected_by"] == "outlier" else "0.6", lw=1)
    pts = np.array(list(xy.values()))
    ax.plot(pts[:, 0], pts[:, 1], "o", color="k", ms=3)
    c = report["consistency"]
    ax.set_title(f"pair graph: {c['accepted']}/{c['pairs']} pairs accepted, "
                 f"RMS residual {c['rms_residual_px']} px\n"
                 f"dashed grey: rejected ({', '.join(f'{k} {v}' for k, v in c['rejected'].items())}); "
                 "dashed red: outlier", fontsize=9)
    ax.set_aspect("equal")
    ax.invert_yaxis()
    ax.set_xlabel("map x (px)")
    ax.set_ylabel("map y (px)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
