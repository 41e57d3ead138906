"""The global mosaic of a free path: any frames with poses, at any heading.

A robot surveys by driving: lanes to and fro (heading 0° and 180°), loops,
whatever path; its poses are wheel odometry, which drifts (adjacent lanes
can be 5 cm apart in odometry after a 15 m drive). The grid's stages
(:mod:`.global_mosaic`) carry over, with three changes:

1. every frame is first *turned into floor axes* by its recorded yaw, onto a
   square canvas that holds it at any yaw (texture outside it reflected, so
   the features' filters see no hard edge, and masked out), and its features
   are computed there: two frames then differ by a shift and the few tenths
   of a degree of odometry heading error, which the pair registration and
   the placement solve handle as for the grid;
2. the pairs to register are those whose footprints, turned by their
   recorded yaws, overlap (successive frames however little, others by
   ``min_pair_overlap``): along the path and, where the path comes back
   (the next lane, a loop), loop closures;
3. each pair's search is sized from the odometry's uncertainty accumulated
   along the path between the two frames: ``base + drift × path length``.

The placements are solved as for the grid (robust pose graph, weakly
anchored to the recorded poses); a frame's yaw is its recorded yaw plus the
small correction solved. The report is the grid's, plus the placement error
against the true poses after the best rigid motion (a free path's map is
known up to where it sits and how it is turned: the odometry's own start).
"""

from __future__ import annotations

import math
from typing import Callable

import cv2
import numpy as np

from groundmap.datasets.errors import UserError
from groundmap.datasets.session import Session

from groundmap.methods.core.features import to_gray
from groundmap.methods.locate.calibration import calibrate

from .compose import MosaicResult, feather_weights, shift_to_canvas
from .compose_tiles import compose_map
from .frame_stream import Prepared, PreparedFrames, register_streamed
from .pair_registration import register_pair
from .pose_graph import solve_placements
from .survey_pairs import Pair, pairs_within

FeatureFn = Callable[[np.ndarray], np.ndarray]


def turned_canvas(gray: np.ndarray, yaw: float, side: int) -> tuple[np.ndarray, np.ndarray]:
    """A frame turned into floor axes on a ``side``-square canvas centred on the frame's centre.

    Canvas pixel ``q`` shows frame pixel ``c_f + R(−yaw)(q − c_s)``; outside
    the frame the texture is reflected (features near the edge stay sound)
    and the returned mask is False.

    Returns
    -------
    canvas : ndarray, float32 (side, side)
    inside : ndarray of bool (side, side)
        Canvas pixels that show the frame.
    """
    h, w = gray.shape
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, s], [-s, c]])          # R(−yaw)
    centre_f = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    centre_s = np.full(2, (side - 1) / 2.0)
    m = np.hstack([rotation, (centre_f - rotation @ centre_s)[:, None]])
    canvas = cv2.warpAffine(gray.astype(np.float32), m, (side, side),
                            flags=cv2.INTER_LANCZOS4 | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT_101)
    inside = cv2.warpAffine(np.ones((h, w), np.uint8), m, (side, side),
                            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP, borderValue=0)
    return canvas, inside.astype(bool)


def footprint(centre: np.ndarray, yaw: float, frame_size: tuple[int, int]) -> np.ndarray:
    """(4, 2) float32 corners (map px) of a frame's view at ``centre`` turned by ``yaw``."""
    h, w = frame_size
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)])
    return (centre + local @ np.array([[c, s], [-s, c]])).astype(np.float32)


def path_lengths(centres: np.ndarray) -> np.ndarray:
    """Distance (px) driven from the first frame to each frame, along the recorded poses in order."""
    steps = np.hypot(*np.diff(centres, axis=0).T) if len(centres) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(steps)])


def free_pairs(centres: np.ndarray, yaws: np.ndarray, frame_size: tuple[int, int], *, min_pair_overlap: float,
               base_search_px: int, drift: float, max_search_px: int):
    """The pairs of a free path: successive frames that overlap at all, others sharing at least
    ``min_pair_overlap`` of a frame; each searched ``base + drift × path length between them``.

    Returns
    -------
    list of :class:`.global_mosaic.Pair`
        ``kind`` ``"path"`` for successive frames, ``"loop"`` for the others.
    """
    area = float(frame_size[0] * frame_size[1])
    corners = [footprint(c, y, frame_size) for c, y in zip(centres, yaws)]
    reach = math.hypot(*frame_size)
    travelled = path_lengths(centres)
    pairs = []
    for a, b in pairs_within(centres, reach):
        if not np.hypot(*(centres[b] - centres[a])) < reach:
            continue
        share = cv2.intersectConvexConvex(corners[a], corners[b])[0] / area
        successive = b == a + 1
        if share >= min_pair_overlap or (successive and share > 0):
            search = int(min(max_search_px, math.ceil(base_search_px + drift * abs(travelled[b] - travelled[a]))))
            offset = centres[b] - centres[a]
            pairs.append(Pair(int(a), int(b), "path" if successive else "loop",
                              (float(offset[0]), float(offset[1])), search))
    return pairs


def free_null_pairs(centres: np.ndarray, pairs: list, side: int, count: int, *, seed: int) -> list:
    """Frames whose canvases cannot overlap, each registered at a real pair's offset and search."""
    if not pairs:
        return []
    reach = max(p.search_px for p in pairs)
    dist = np.hypot(centres[:, None, 0] - centres[None, :, 0], centres[:, None, 1] - centres[None, :, 1])
    ia, ib = np.nonzero(dist >= side + 2 * reach)
    if not len(ia):
        return []
    rng = np.random.default_rng(seed)
    picked = rng.choice(len(ia) * len(pairs), size=min(count, len(ia) * len(pairs)), replace=False)
    out = []
    for k in np.sort(picked):
        far, template = divmod(int(k), len(pairs))
        t = pairs[template]
        out.append(Pair(int(ia[far]), int(ib[far]), t.kind, t.nominal, t.search_px))
    return out


def rigid_placement_error(placements: np.ndarray, reference: np.ndarray, mm_per_px: float) -> dict:
    """RMS and largest distance (px, mm) after the best rotation and shift of the placements onto
    the reference (least squares, Kabsch)."""
    p = placements[:, :2] - placements[:, :2].mean(axis=0)
    q = reference - reference.mean(axis=0)
    u, _, vt = np.linalg.svd(p.T @ q)
    d = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, d]) @ vt
    dist = np.hypot(*(p @ rotation - q).T)
    rms = float(np.sqrt(np.mean(dist ** 2)))
    turn = math.degrees(math.atan2(rotation[0, 1], rotation[0, 0]))
    return {"rms_px": round(rms, 3), "max_px": round(float(dist.max()), 3), "rms_mm": round(rms * mm_per_px, 3),
            "max_mm": round(float(dist.max()) * mm_per_px, 3), "turn_deg": round(turn, 4)}


def mosaic_free_path(survey: Session, features: FeatureFn, *, min_overlap: float = 0.5, score: str = "schwartz",
                     min_pair_overlap: float = 0.1, false_match_rate: float = 0.01, null_samples: int = 200,
                     max_deviation: float = 0.75, border_px: int = 4, loss: str = "huber",
                     prior_weight: float = 1e-3, seed: int = 0, base_search_px: int = 16,
                     odometry_drift_pct: float = 2.0, max_search_px: int = 96,
                     register: Callable = register_pair) -> MosaicResult:
    """Mosaic a free-path survey: frames turned into floor axes, every overlapping pair, all placed at once.

    Parameters
    ----------
    survey : Session
        Every frame needs a pose (odometry is fine) and ``mm_per_px``.
    features : callable
        ``features(gray) -> ndarray``, as for :func:`.global_mosaic.mosaic_global`.
    base_search_px : int
        Search half-width of two frames next to each other on the path.
    odometry_drift_pct : float
        How far (percent of the path driven between two frames) their
        recorded poses may disagree: twice the 1 % a wheeled robot's
        odometry drifts, so the search holds the true offset.
    max_search_px : int
        Largest search half-width (pairs far apart along the path).
    Other parameters as for :func:`.global_mosaic.mosaic_global`.

    Returns
    -------
    MosaicResult
        Placements ``(x, y, yaw)`` of every frame (the recorded yaw plus the
        solved correction), the feathered mosaics, the report.
    """
    from .global_mosaic import _report, _true_centres, accept

    if survey.mm_per_px is None or not survey.mm_per_px > 0:
        raise UserError("survey has no mm_per_px (ground sampling distance); give it with --mm-per-px")
    poses = survey.poses_array()
    if np.isnan(poses).any():
        missing = int(np.isnan(poses[:, 0]).sum())
        raise UserError(f"free-path survey: {missing} of {len(survey)} frames have no pose; the global mosaic "
                        "needs a pose (odometry will do) for every frame")
    sizes = {f.image.shape[:2] for f in survey.frames}
    if len(sizes) != 1:
        raise UserError(f"survey frames differ in size ({sorted(sizes)}); a map needs frames of one size")
    frame_size = sizes.pop()
    scale = 1000.0 / survey.mm_per_px
    centres, yaws = poses[:, :2] * scale, poses[:, 2]
    side = int(math.ceil(math.hypot(*frame_size))) + 2 * border_px + 2
    used = list(range(len(survey)))

    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * border_px + 3, 2 * border_px + 3))

    def turned(i: int):
        return turned_canvas(to_gray(survey.frames[i].image), float(yaws[i]), side)

    def prepared(i: int) -> Prepared:
        gray, inside = turned(i)
        return Prepared(features(gray), cv2.erode(inside.astype(np.uint8), kernel).astype(bool))

    frames = PreparedFrames(prepared)
    pairs = free_pairs(centres, yaws, frame_size, min_pair_overlap=min_pair_overlap, base_search_px=base_search_px,
                       drift=odometry_drift_pct / 100.0, max_search_px=max_search_px)
    nulls = free_null_pairs(centres, pairs, side, null_samples, seed=seed)
    options = {"score": score, "min_overlap": min_overlap}
    null_matches = register_streamed(nulls, frames, register, options, desc="null pairs")
    try:
        pair_threshold = calibrate([m.score for m in null_matches], false_match_rate)
    except UserError as exc:
        raise UserError(f"free-path mosaic: survey too small to calibrate the pair threshold ({exc})") from exc
    matches = register_streamed(pairs, frames, register, options, desc="pairs")
    verdicts = [accept(p, m, pair_threshold.threshold, max_deviation) for p, m in zip(pairs, matches)]
    rows = [(p.a, p.b, m.dx, m.dy, max(m.overlap_px, 1) / float(np.prod(frame_size)))
            for p, m, v in zip(pairs, matches, verdicts) if not v]
    prior = np.column_stack([centres, np.zeros(len(used))])
    solved = solve_placements(len(used), np.array(rows, float).reshape(-1, 5), prior=prior,
                              prior_weight=prior_weight, rotation=True, loss=loss)

    placements = solved.placements.copy()
    placements[:, 2] = np.angle(np.exp(1j * (yaws + solved.placements[:, 2])))
    placements, shape = shift_to_canvas(placements, frame_size)
    on_canvas = np.column_stack([placements[:, :2], solved.placements[:, 2]])

    def layers(i: int):
        gray, inside = turned(i)
        return [features(gray), gray], feather_weights(inside)

    feature_mosaic, gray_mosaic = compose_map(used, layers, on_canvas[used], shape, frame_size=(side, side))

    true_centres = _true_centres(survey)
    report = _report(pairs, matches, verdicts, solved, placements, used, centres, true_centres, survey.mm_per_px)
    if true_centres is not None:
        report["consistency"]["vs_true_poses_rigid"] = rigid_placement_error(placements, true_centres,
                                                                             survey.mm_per_px)
    report.update({"strategy": "global", "path": "free", "score": score, "nominal_source": "recorded",
                   "base_search_px": base_search_px, "odometry_drift_pct": odometry_drift_pct,
                   "max_search_px": max_search_px, "border_px": border_px,
                   "pair_kinds": {k: sum(p.kind == k for p in pairs) for k in ("path", "loop")},
                   "pair_threshold": pair_threshold.to_dict(), "solver": solved.report})
    return MosaicResult(placements=placements, features=feature_mosaic, gray=gray_mosaic, report=report)
