"""Which survey frames to register with which: neighbours that overlap, and a null of frames that cannot.

The overlapping pairs come from a spatial index of the frames' nominal
centres (a KD-tree, :func:`pairs_within`): a frame has a handful of
neighbours whatever the survey's size, so listing them costs about the
number of frames, where trying every pair cost its square (3.2 million for
the 2,520 frames of a 10 m × 10 m floor).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ...datasets._plan import SurveyPlan
from ...datasets._session import Session


def pairs_within(points: np.ndarray, reach: float) -> np.ndarray:
    """Index pairs ``(i, j)``, ``i < j``, of points at most ``reach`` apart, sorted by ``i`` then ``j``.

    Callers apply their exact test to these candidates (a KD-tree's ``query_pairs`` keeps
    distances ``<= reach``).
    """
    if len(points) < 2:
        return np.zeros((0, 2), int)
    found = cKDTree(np.asarray(points, float)).query_pairs(float(reach), output_type="ndarray")
    found = np.sort(found.reshape(-1, 2), axis=1)
    return found[np.lexsort((found[:, 1], found[:, 0]))]


@dataclass(frozen=True)
class Pair:
    """Two frames expected to overlap (or, for the null, known not to).

    Attributes
    ----------
    a, b : int
        Survey indices.
    kind : str
        ``"stop"`` (same column), ``"column"`` (same stop) or ``"diagonal"``.
    nominal : (float, float)
        Expected offset of b's centre from a's, map pixels.
    search_px : int
        Half-width of the search around ``nominal``.
    """

    a: int
    b: int
    kind: str
    nominal: tuple[float, float]
    search_px: int


def nominal_centres(survey: Session, plan: SurveyPlan) -> tuple[np.ndarray, str]:
    """Map-pixel centres the survey meant to take: recorded poses when every frame has one, else the plan.

    Returns
    -------
    centres : ndarray, shape (N, 2)
    source : str
        ``"recorded"`` or ``"plan"``.
    """
    scale = 1000.0 / survey.mm_per_px
    poses = survey.poses_array()
    if len(poses) and not np.isnan(poses[:, :2]).any():
        return poses[:, :2] * scale, "recorded"
    return np.array([[p.x_m, p.y_m] for p in map(plan.nominal_pose, range(len(plan)))]) * scale, "plan"


def _overlap_fraction(offset: np.ndarray, frame_size: tuple[int, int]) -> float:
    h, w = frame_size
    return max(0.0, w - abs(offset[0])) * max(0.0, h - abs(offset[1])) / float(w * h)


def _kind(plan: SurveyPlan, a: int, b: int) -> str:
    (ca, sa), (cb, sb) = plan.grid_position(a), plan.grid_position(b)
    return "stop" if ca == cb else ("column" if sa == sb else "diagonal")


def overlapping_pairs(centres: np.ndarray, columns: list[list[int]], plan: SurveyPlan,
                      frame_size: tuple[int, int], *, min_pair_overlap: float, stop_search_px: int,
                      column_search_px: int) -> list[Pair]:
    """The pairs to register: successive stops of a column (the thesis's seams, however narrow)
    and every other pair of used frames whose nominal footprints share at least
    ``min_pair_overlap`` of a frame (more stops down a column, across columns, diagonals).

    Only frames whose centres lie closer than a frame's diagonal can overlap: those come from a
    KD-tree of the centres (:func:`pairs_within`), so the cost grows with the pairs, not with
    the square of the frames. Ordered as every pair of used frames in turn would be.
    """
    successive = {(a, b) for col in columns for a, b in zip(col, col[1:])}
    used = [i for col in columns for i in col]
    pairs = []
    for k, m in pairs_within(centres[used], math.hypot(*frame_size)):
        a, b = used[k], used[m]
        offset = centres[b] - centres[a]
        share = _overlap_fraction(offset, frame_size)
        if share >= min_pair_overlap or ((a, b) in successive and share > 0):
            kind = _kind(plan, a, b)
            pairs.append(Pair(a, b, kind, (float(offset[0]), float(offset[1])),
                              stop_search_px if kind == "stop" else column_search_px))
    return pairs


def null_pairs(centres: np.ndarray, used: list[int], neighbours: list[Pair], plan: SurveyPlan,
               frame_size: tuple[int, int], count: int, *, seed: int) -> list[Pair]:
    """Frames that cannot overlap, each to be registered at a real neighbour's nominal offset.

    A pair is "known not to overlap" when its nominal footprints stay apart
    even after the widest search. Each such ordered pair is combined with one
    neighbour offset per grid step (the median nominal offset of, e.g., all
    "one stop down" pairs) and ``count`` combinations are drawn without
    replacement, so the null sees every kind of seam the real pairs have.
    """
    h, w = frame_size
    reach = max((p.search_px for p in neighbours), default=0)
    groups: dict[tuple[int, int], list[Pair]] = {}
    for p in neighbours:
        (ca, sa), (cb, sb) = plan.grid_position(p.a), plan.grid_position(p.b)
        groups.setdefault((cb - ca, sb - sa), []).append(p)
    templates = [(g[0].kind, tuple(np.median([q.nominal for q in g], axis=0)), g[0].search_px)
                 for g in groups.values()]
    xy = centres[used]
    far = ((np.abs(xy[None, :, 0] - xy[:, None, 0]) >= w + 2 * reach)
           | (np.abs(xy[None, :, 1] - xy[:, None, 1]) >= h + 2 * reach))
    ia, ib = np.nonzero(far)
    total = len(ia) * len(templates)
    if total == 0:
        return []
    rng = np.random.default_rng(seed)
    picked = np.sort(rng.choice(total, size=min(count, total), replace=False))
    out = []
    for k in picked:
        pair, t = divmod(int(k), len(templates))
        kind, nominal, search = templates[t]
        out.append(Pair(used[ia[pair]], used[ib[pair]], kind, (float(nominal[0]), float(nominal[1])), search))
    return out
