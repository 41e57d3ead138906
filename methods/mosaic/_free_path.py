"""The global mosaic of a free path: any frames with poses, at any heading.

A robot surveys by driving: lanes to and fro (heading 0° and 180°), loops,
whatever path; its poses are wheel odometry, which drifts (adjacent lanes
can be 5 cm apart in odometry after a 15 m drive). The grid's stages
(:class:`._layout.GridLayout`) carry over, with three changes:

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

import cv2
import numpy as np

from ...datasets._session import Session
from ...errors import UserError
from ..core._features import to_gray
from ._compose import feather_weights
from ._frame_stream import Prepared
from ._layout import FeatureFn, Layout
from ._options import MosaicRun
from ._survey_pairs import Pair, pairs_within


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
    list of :class:`._survey_pairs.Pair`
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


class FreePathLayout(Layout):
    """A free path: frames turned into floor axes by their recorded yaws, pairs by turned footprints,
    searches grown with the odometry's drift along the path.

    Every frame needs a pose (odometry is fine); ``options.stop_search_px`` is
    the search of two frames next to each other on the path.
    """

    too_small = "free-path mosaic: survey too small to calibrate the pair threshold ({reason})"
    rigid = True

    def __init__(self, survey: Session, features: FeatureFn, options: MosaicRun):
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
        self.yaws = poses[:, 2]
        self.side = int(math.ceil(math.hypot(*frame_size))) + 2 * options.border_px + 2
        super().__init__(survey, features, options, list(range(len(survey))), frame_size,
                         poses[:, :2] * (1000.0 / survey.mm_per_px), (self.side, self.side))
        size = 2 * options.border_px + 3
        self.kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (size, size))

    def turned(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """The frame's gray values turned into floor axes (:func:`turned_canvas`) and the pixels it shows."""
        return turned_canvas(to_gray(self.survey.frames[frame].image), float(self.yaws[frame]), self.side)

    def prepare(self, frame: int) -> Prepared:
        gray, inside = self.turned(frame)
        return Prepared(self.features(gray), cv2.erode(inside.astype(np.uint8), self.kernel).astype(bool))

    def pairs(self) -> list[Pair]:
        o = self.options
        return free_pairs(self.centres, self.yaws, self.frame_size, min_pair_overlap=o.min_pair_overlap,
                          base_search_px=o.stop_search_px, drift=o.odometry_drift_pct / 100.0,
                          max_search_px=o.max_search_px)

    def nulls(self, pairs: list[Pair]) -> list[Pair]:
        return free_null_pairs(self.centres, pairs, self.side, self.options.null_samples, seed=self.options.seed)

    def prior(self) -> np.ndarray:
        return np.column_stack([self.centres, np.zeros(len(self.used))])

    def heading(self, solved_yaw: np.ndarray) -> np.ndarray:
        """The recorded yaw plus the small correction solved."""
        return np.angle(np.exp(1j * (self.yaws + solved_yaw)))

    def layers(self, frame: int) -> tuple[list, np.ndarray]:
        gray, inside = self.turned(frame)
        return [self.features(gray), gray], feather_weights(inside)

    def describe(self, pairs: list[Pair]) -> dict:
        o = self.options
        return {"path": "free", "nominal_source": "recorded", "base_search_px": o.stop_search_px,
                "odometry_drift_pct": o.odometry_drift_pct, "max_search_px": o.max_search_px,
                "pair_kinds": {k: sum(p.kind == k for p in pairs) for k in ("path", "loop")}}
