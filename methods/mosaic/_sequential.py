"""Sequential mosaicing, the thesis's procedure (Section 4.3).

Named stages, each a function:

1. ``frames_in_use`` — which stops of every column go into the map ("17
   boundaries": all; "9 boundaries": stops 0, 2, 4, …);
2. ``chain_column`` — each stop matched to the previous one in their overlap,
   the search bounded around the nominal stop step of the survey plan;
3. ``compose_column`` — the column's frames juxtaposed at whole pixels;
4. ``merge_columns`` — the right strip of column k matched to the left strip
   of column k+1 around the nominal column step, left to right;
5. the map: every frame at its column's offset plus its place in the column,
   features and gray values juxtaposed with the same placements.

Frames are placed at whole pixels so that juxtaposing copies pixels without
resampling them (as the thesis pasted images); the chain itself runs in
sub-pixel offsets, so rounding does not accumulate along a column. Errors do
accumulate along the chain, as the thesis observed (Section 5.2.1); the
global pair-graph strategy exists for that.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from tqdm import tqdm

from ...datasets._plan import SurveyPlan, grid_plan
from ...datasets._session import Session
from ...errors import UserError, cut_short
from ..core._features import to_gray
from ._compose import MosaicResult, compose, shift_to_canvas
from ._options import MosaicRun
from ._pair_registration import register_pair
from ._scale_check import scale_check
from ._survey_pairs import nominal_centres

FeatureFn = Callable[[np.ndarray], np.ndarray]


def frames_in_use(plan: SurveyPlan, every_other: bool) -> list[list[int]]:
    """Survey indices of the frames that go into each column of the map.

    Parameters
    ----------
    plan : SurveyPlan
        The survey grid (frame ``k`` is column ``k // stops``, stop ``k % stops``).
    every_other : bool
        Use stops 0, 2, 4, … only (the thesis's "9 boundaries" of a
        17-stop column) instead of every stop ("17 boundaries").
    """
    stride = 2 if every_other else 1
    return [[col * plan.stops + stop for stop in range(0, plan.stops, stride)]
            for col in range(plan.columns)]


def _centre_offset(frame_size: tuple[int, int]) -> np.ndarray:
    h, w = frame_size
    return np.array([(w - 1) / 2.0, (h - 1) / 2.0])


def _placements(tops: np.ndarray, frame_size: tuple[int, int]) -> np.ndarray:
    """``(x, y, yaw=0)`` of frame centres from top-left pixel positions."""
    return np.column_stack([tops + _centre_offset(frame_size), np.zeros(len(tops))])


def chain_column(feats: list[np.ndarray], step_px: float, search_px: int, *, score: str,
                 min_overlap: float) -> tuple[np.ndarray, list]:
    """Top-left positions of a column's frames, each matched to the one before.

    Parameters
    ----------
    feats : list of ndarray
        Feature images of the column's frames, first stop first.
    step_px : float
        Nominal step between successive frames along +y (map pixels).
    search_px : int
        Half-width of the search around the nominal step, in x and y.
    score, min_overlap
        See :func:`methods.mosaic._pair_registration.register_pair`.

    Returns
    -------
    tops : ndarray, shape (n, 2)
        Sub-pixel top-left positions relative to the first frame's.
    matches : list of PairMatch
        One per successive pair.
    """
    tops = np.zeros((len(feats), 2))
    matches = []
    for i in range(1, len(feats)):
        match = register_pair(feats[i - 1], feats[i], (0.0, step_px), search_px, score=score,
                              min_overlap=min_overlap)
        tops[i] = tops[i - 1] + (match.dx, match.dy)
        matches.append(match)
    return tops, matches


def compose_column(feats: list[np.ndarray], tops: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Juxtapose a column's frames at whole-pixel top-left positions.

    Returns
    -------
    mosaic : ndarray
        The column's feature mosaic.
    covered : ndarray of bool
        Pixels some frame covers.
    origin : ndarray, shape (2,)
        Position of the mosaic's pixel (0, 0) in the column's frame (where
        the first frame's top-left is (0, 0)).
    """
    frame_size = feats[0].shape
    placements = _placements(tops, frame_size)
    shifted, shape = shift_to_canvas(placements, frame_size)
    mosaic, coverage = compose(feats, shifted, shape, mode="juxtapose")
    return mosaic, coverage > 0, placements[0, :2] - shifted[0, :2]


def merge_columns(columns: list[tuple[np.ndarray, np.ndarray, np.ndarray]], step_px: float,
                  search_px: int, *, score: str, min_overlap: float) -> tuple[np.ndarray, list]:
    """Offsets of every column's first frame, each column matched to the one on its left.

    Parameters
    ----------
    columns : list of (mosaic, covered, origin)
        Output of :func:`compose_column` per column, left to right.
    step_px : float
        Nominal column step along +x (map pixels).
    search_px : int
        Half-width of the search around the nominal step, in x and y.

    Returns
    -------
    offsets : ndarray, shape (columns, 2)
        Sub-pixel top-left position of each column's first frame relative to
        the first column's first frame.
    matches : list of PairMatch
        One per neighbouring column pair (offsets between the column mosaics).
    """
    offsets = np.zeros((len(columns), 2))
    matches = []
    for k in range(1, len(columns)):
        (left, left_cov, left_origin), (right, right_cov, right_origin) = columns[k - 1], columns[k]
        nominal = np.array([step_px, 0.0]) + right_origin - left_origin
        match = register_pair(left, right, nominal, search_px, score=score, mask_a=left_cov,
                              mask_b=right_cov, min_overlap=min_overlap)
        offsets[k] = offsets[k - 1] + (match.dx, match.dy) - right_origin + left_origin
        matches.append(match)
    return offsets, matches


def free_path_refusal() -> str:
    """The one-line refusal of a free-path survey by the thesis's grid mosaic, naming who maps it."""
    from .._registry import describe, names

    takers = sorted(name for name in names() if describe(name)[1].get("mosaic") == "global")
    return ("the survey is a free path (no grid of columns and stops); the thesis's sequential mosaic needs the "
            f"grid: use {', '.join(takers)} or set mosaic=global")


def survey_layout(survey: Session, plan: SurveyPlan | None, every_other: bool
                  ) -> tuple[SurveyPlan, list[list[int]], list[int], tuple[int, int]]:
    """Check a survey can be mosaiced and say which frames go in.

    Returns
    -------
    plan : SurveyPlan
        The given plan, else the survey's (:func:`datasets._plan.grid_plan`; a
        free path is refused with :func:`free_path_refusal`).
    columns : list of list of int
        Frame indices in use per column (:func:`frames_in_use`).
    used : list of int
        The same, flattened in survey order.
    frame_size : (int, int)
        ``(H, W)`` shared by every frame in use.
    """
    if survey.mm_per_px is None or not survey.mm_per_px > 0:
        raise UserError("survey has no mm_per_px (ground sampling distance); give it with --mm-per-px")
    if plan is None:
        plan = grid_plan(survey)
        if plan is None:
            raise UserError(free_path_refusal())
    if len(plan) > len(survey):
        raise UserError(cut_short(f"the survey (a {plan.columns} × {plan.stops} grid)", len(survey), len(plan)))
    if len(plan) != len(survey):
        raise UserError(f"survey has {len(survey)} frames but its plan is {plan.columns} columns × "
                        f"{plan.stops} stops = {len(plan)}; fix the plan or the survey")
    columns = frames_in_use(plan, every_other)
    used = [i for col in columns for i in col]
    sizes = {survey.frames[i].image.shape[:2] for i in used}
    if len(sizes) != 1:
        raise UserError(f"survey frames differ in size ({sorted(sizes)}); a map needs frames of one size")
    return plan, columns, used, sizes.pop()


def mosaic_sequential(survey: Session, features: FeatureFn, *, plan: SurveyPlan | None = None,
                      options: MosaicRun | None = None) -> MosaicResult:
    """Mosaic a survey column by column, then merge the columns left to right.

    Parameters
    ----------
    survey : Session
        Frames taken column by column; needs ``mm_per_px``.
    features : callable
        ``features(gray) -> ndarray``: the map type's feature image of one
        float32 gray frame (real or complex). Frames are matched and the
        feature mosaic is composed in these features.
    plan : SurveyPlan, optional
        The survey grid; default :func:`datasets._plan.plan_of`.
    options : MosaicRun, optional
        Read here: ``every_other`` ("9 boundaries": stops 0, 2, …, the others
        get NaN placements), ``stop_search_px`` and ``column_search_px`` (the
        searches around the nominal stop and column steps), ``min_overlap``,
        ``score`` and ``scale_tolerance_pct``.

    Returns
    -------
    MosaicResult
        Placements in map pixels of every survey frame (NaN rows for unused
        ones), the feature mosaic, the uint8 gray mosaic composed with the
        same placements, and a report of every pair's offset and score and
        of the scale check (:mod:`._scale_check`) over the chain's seams.
    """
    o = options or MosaicRun()
    plan, columns, used, frame_size = survey_layout(survey, plan, o.every_other)
    stop_step_px = (2 if o.every_other else 1) * plan.stop_step_mm / survey.mm_per_px
    column_step_px = plan.column_step_mm / survey.mm_per_px

    grays, feats = {}, {}
    for i in tqdm(used, desc="features", unit="frame", leave=False, disable=None):
        grays[i] = to_gray(survey.frames[i].image)
        feats[i] = features(grays[i])
    tops_in_column, stop_matches, composed = _chain_columns(columns, feats, stop_step_px, o)
    offsets, column_matches = merge_columns(composed, column_step_px, o.column_search_px, score=o.score,
                                            min_overlap=o.min_overlap)

    placements = np.full((len(survey), 3), np.nan)
    for col, tops, offset in zip(columns, tops_in_column, offsets):
        placements[col] = _placements(tops + np.rint(offset), frame_size)
    placements, shape = shift_to_canvas(placements, frame_size)
    feature_mosaic, _ = compose([feats[i] for i in used], placements[used], shape, mode="juxtapose")
    gray_mosaic, _ = compose([grays[i] for i in used], placements[used], shape, mode="juxtapose")

    report = {"strategy": "sequential", "score": o.score, "every_other": o.every_other,
              "stop_search_px": o.stop_search_px, "column_search_px": o.column_search_px,
              "stop_step_px": stop_step_px, "column_step_px": column_step_px,
              **_chain_report(columns, stop_matches, column_matches),
              **_chain_scale(survey, plan, columns, placements, [m for ms in stop_matches for m in ms] + column_matches,
                             o.scale_tolerance_pct)}
    return MosaicResult(placements=placements, features=feature_mosaic,
                        gray=np.clip(np.rint(gray_mosaic), 0, 255).astype(np.uint8), report=report)


def _chain_columns(columns: list[list[int]], feats: dict, stop_step_px: float, o: MosaicRun
                   ) -> tuple[list[np.ndarray], list[list], list[np.ndarray]]:
    """Chain every column's stops (:func:`chain_column`): each column's whole-pixel tops, its stop matches
    and its composed feature strip."""
    tops_in_column, stop_matches, composed = [], [], []
    for col in tqdm(columns, desc="columns", unit="column", leave=False, disable=None):
        col_feats = [feats[i] for i in col]
        tops, matches = chain_column(col_feats, stop_step_px, o.stop_search_px, score=o.score,
                                     min_overlap=o.min_overlap)
        tops = np.rint(tops)
        tops_in_column.append(tops)
        stop_matches.append(matches)
        composed.append(compose_column(col_feats, tops))
    return tops_in_column, stop_matches, composed


def _chain_report(columns: list[list[int]], stop_matches: list[list], column_matches: list) -> dict:
    """Every seam of the chain (stops down each column, then the columns) and how many failed."""
    all_matches = [m for ms in stop_matches for m in ms] + column_matches
    return {"stops": [{"a": col[j], "b": col[j + 1], **m.to_dict()}
                      for col, matches in zip(columns, stop_matches) for j, m in enumerate(matches)],
            "columns": [{"a": k, "b": k + 1, **m.to_dict()} for k, m in enumerate(column_matches)],
            "unmatched": sum(m.score <= 0 for m in all_matches), "at_edge": sum(m.at_edge for m in all_matches)}


def _chain_scale(survey: Session, plan: SurveyPlan, columns: list[list[int]], placements: np.ndarray,
                 seams: list, tolerance_pct: float) -> dict:
    """The scale check (:func:`._scale_check.scale_check`) over the chain's seams that matched inside
    their search (``seams``: the stop matches of each column, then the column matches): successive
    stops and the first frames of neighbouring columns, placed against their recorded (or planned) centres."""
    links = [(a, b) for col in columns for a, b in zip(col, col[1:])]
    links += [(left[0], right[0]) for left, right in zip(columns, columns[1:])]
    links = np.array([link for link, m in zip(links, seams) if m.score > 0 and not m.at_edge], int).reshape(-1, 2)
    centres, _ = nominal_centres(survey, plan)
    check, warning = scale_check(placements[links[:, 1], :2] - placements[links[:, 0], :2],
                                 centres[links[:, 1]] - centres[links[:, 0]], survey.mm_per_px,
                                 tolerance_pct=tolerance_pct)
    return {"scale": check, "warnings": [warning] if warning else []}
