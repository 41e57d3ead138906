"""ORB keypoints as a feature-matching baseline (not in the thesis).

Map: the survey mosaiced as the ``gray17`` map is (gray values normalized,
every stop, Schwartz-score pair matching, frames juxtaposed), and ORB
keypoints detected on the resulting uint8 gray mosaic; their positions,
angles, sizes, pyramid levels and descriptors are saved with the map. The
gray-normalized mosaic is chosen because its pair matching is the most
robust of the thesis's at small overlaps, and ORB then sees the raw gray
values a query has. The map keeps every keypoint ORB finds: a small query's
keypoints are few and mostly weak, and a query keypoint can only match if
the map kept the same one, so thinning the map loses matches.

Locate, in two stages (Lowe's recipe: nearest neighbours, ratio test, Hough
vote, geometric fit):

1. *Where* (skipped with a tracking prior): the query's ORB keypoints (its
   border reflected so keypoints near the edge still get a descriptor) are
   matched to the map's in a FLANN LSH index per pyramid level, kept by
   Lowe's ratio test, and each match votes for the map position of the query
   centre through the rotation between the two keypoints' angles. The best
   few vote peaks become tracking windows.
2. *Fit*, in a window: each query keypoint is matched by brute-force Hamming
   distance to the map keypoints of its own pyramid level that the query can
   cover there (the camera height is fixed, so a feature keeps its scale),
   kept by the ratio test, and a similarity (rotation, uniform scale,
   translation) is fitted by RANSAC. The query's centre goes through it; its
   rotation is the yaw. Too few inliers, a scale far from 1 or a centre
   outside the window means no place there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ...errors import UserError
from .._config import locate_field, whole_number
from .._estimate import Estimate
from .._map import GroundMap
from .._registry import register
from ..core._evidence import InlierEvidence
from ..core._features import normalize_gray
from ..core._votes import vote_centres, vote_peaks
from ..locate._pipeline import LocatePipeline, Match, Query
from ..locate._rules import InlierRule
from ..mosaic._compose import MosaicResult, frame_transform
from ._feature_method import MosaicConfig, MosaicMethod, tracking_prior

#: OpenCV's id of the LSH index in FLANN (``cvflann::FLANN_INDEX_LSH``).
FLANN_INDEX_LSH = 6

#: Smallest vote bin (px): the keypoints of the coarsest pyramid levels are this uncertain.
MIN_VOTE_BIN_PX = 8.0


@dataclass(frozen=True)
class OrbConfig(MosaicConfig):
    """ORB detection, matching, the vote and the similarity fit.

    Attributes
    ----------
    map_keypoints, query_keypoints : int
        Most keypoints kept on the map and on a query (strongest first). The
        map's bound is far above what a map holds (~140 000 on the default
        2112×2032 map) so it keeps every one; a query's 500 strongest give a
        large crop ample inliers while bounding the matching cost.
    scale_factor : float
        Pyramid scale step of the ORB detector.
    levels : int
        Pyramid levels.
    patch_size : int
        Side (px) of the patch a descriptor samples; also the detector's
        border.
    fast_threshold : int
        FAST corner threshold (gray levels).
    ratio : float
        Lowe's ratio test: keep a match when its Hamming distance is below
        ``ratio`` times the second nearest.
    lsh_tables, lsh_key_bits : int
        FLANN LSH index of the vote: hash tables and bits per key. 16-bit
        keys give 65 536 buckets per table, more than a pyramid level's
        keypoints, so a lookup returns a handful of candidates; 16 tables let
        a true match (typically ~40 of 256 bits apart) share a key in at
        least one of them about two times in three.
    angle_error_deg : float
        Largest error of ORB's keypoint orientation (intensity centroid; ~15°
        at the 99th percentile on floor textures). A vote's error is this
        angle times its lever arm, up to half the query's diagonal, which
        sets the vote bin.
    vote_peaks : int
        How many vote peaks are tried as windows, best first, until one fits.
    min_votes : int
        Fewest votes a peak needs (two random votes share a bin far more
        often than three).
    ransac_px : float
        RANSAC inlier threshold (map px).
    min_inliers : int
        Fewest RANSAC inliers to claim a place.
    max_scale_change : float
        Largest accepted ``|scale − 1|`` of the fitted similarity.
    seed : int
        Seed of OpenCV's random generator for the LSH index and RANSAC
        (deterministic answers).
    """

    map_keypoints: int = 1_000_000
    query_keypoints: int = locate_field(500)
    scale_factor: float = 1.2
    levels: int = 8
    patch_size: int = 31
    fast_threshold: int = 10
    ratio: float = locate_field(0.8)
    lsh_tables: int = locate_field(16)
    lsh_key_bits: int = locate_field(16)
    angle_error_deg: float = locate_field(15.0)
    vote_peaks: int = locate_field(3)
    min_votes: int = locate_field(3)
    ransac_px: float = locate_field(3.0)
    min_inliers: int = locate_field(8)
    max_scale_change: float = locate_field(0.2)
    seed: int = locate_field(0)

    def __post_init__(self):
        for name in ("map_keypoints", "query_keypoints", "levels", "patch_size", "min_inliers", "lsh_tables",
                     "vote_peaks", "min_votes"):
            whole_number(name, getattr(self, name), 1)
        if self.min_inliers < 3:
            raise UserError(f"min_inliers={self.min_inliers}: a similarity needs at least 3 inliers")
        whole_number("lsh_key_bits", self.lsh_key_bits, 1, 32)
        if not self.scale_factor > 1.0:
            raise UserError(f"scale_factor={self.scale_factor}: need a pyramid step > 1")
        if not 0.0 < self.ratio <= 1.0:
            raise UserError(f"ratio={self.ratio}: need a ratio-test threshold in (0, 1]")
        if not 0.0 <= self.angle_error_deg < 90.0:
            raise UserError(f"angle_error_deg={self.angle_error_deg}: need an angle in [0, 90) degrees")
        if not (self.ransac_px > 0 and self.max_scale_change > 0):
            raise UserError("ransac_px and max_scale_change must be > 0")


@dataclass(frozen=True, eq=False)
class Keypoints:
    """ORB keypoints: positions ``xy`` (px), angles (degrees), pyramid levels and descriptors."""

    xy: np.ndarray
    angle: np.ndarray
    octave: np.ndarray
    descriptors: np.ndarray

    def __len__(self) -> int:
        return len(self.xy)


def _covered(placements: np.ndarray, frame_size: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    """uint8 mask (255) of the map pixels some frame covers."""
    ones = np.full(frame_size, 255, np.uint8)
    mask = np.zeros(shape, np.uint8)
    for placement in placements[~np.isnan(placements[:, 0])]:
        mask |= cv2.warpAffine(ones, frame_transform(placement, frame_size), shape[::-1],
                               flags=cv2.INTER_NEAREST)
    return mask


def _ratio_pairs(pairs, ratio: float) -> list[tuple[int, int]]:
    """``(query, train)`` indices of the k=2 matches that pass Lowe's ratio test."""
    return [(m.queryIdx, m.trainIdx) for m, n in (p for p in pairs if len(p) == 2) if m.distance < ratio * n.distance]


class OrbIndex:
    """The map's keypoints arranged for matching: an LSH index and a row order per pyramid level.

    Parameters
    ----------
    keypoints : Keypoints
        The map's keypoints.
    tables, key_bits : int
        FLANN LSH hash tables and bits per key.
    seed : int
        Seed of OpenCV's random generator, which picks the hashed bits.

    Notes
    -----
    Pickling keeps the keypoints and the options; the LSH indexes (OpenCV
    objects) are rebuilt on unpickling.
    """

    def __init__(self, keypoints: Keypoints, *, tables: int, key_bits: int, seed: int):
        self.keypoints, self.tables, self.key_bits, self.seed = keypoints, tables, key_bits, seed
        self._build()

    def _build(self) -> None:
        kp = self.keypoints
        cv2.setRNGSeed(self.seed)
        self._levels = {}
        for octave in np.unique(kp.octave):
            members = np.flatnonzero(kp.octave == octave)
            members = members[np.argsort(kp.xy[members, 1], kind="stable")]  # by row, for windows
            lsh = None
            if len(members) >= 2:
                lsh = cv2.FlannBasedMatcher(dict(algorithm=FLANN_INDEX_LSH, table_number=self.tables,
                                                 key_size=self.key_bits, multi_probe_level=0), {})
                lsh.add([kp.descriptors[members]])
                lsh.train()
            self._levels[int(octave)] = (members, kp.xy[members, 1].copy(), lsh)

    def __getstate__(self) -> dict:
        return {"keypoints": self.keypoints, "tables": self.tables, "key_bits": self.key_bits, "seed": self.seed}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._build()

    def nearest(self, query: Keypoints, ratio: float) -> tuple[np.ndarray, np.ndarray]:
        """Approximate ratio-test matches ``(query indices, map indices)`` over the whole map, level by level."""
        found_q, found_m = [], []
        for octave in np.unique(query.octave):
            members, _, lsh = self._levels.get(int(octave), (None, None, None))
            if lsh is None:
                continue
            rows = np.flatnonzero(query.octave == octave)
            pairs = _ratio_pairs(lsh.knnMatch(query.descriptors[rows], k=2), ratio)
            found_q += [rows[q] for q, _ in pairs]
            found_m += [members[m] for _, m in pairs]
        return np.array(found_q, np.int64), np.array(found_m, np.int64)

    def in_window(self, octave: int, window) -> np.ndarray:
        """Map keypoints of one pyramid level inside ``window = (x0, y0, x1, y1)``."""
        if int(octave) not in self._levels:
            return np.zeros(0, np.int64)
        members, rows, _ = self._levels[int(octave)]
        x0, y0, x1, y1 = window
        band = members[np.searchsorted(rows, y0, "left"):np.searchsorted(rows, y1, "right")]
        x = self.keypoints.xy[band, 0]
        return band[(x >= x0) & (x <= x1)]


@register
class Orb(MosaicMethod):
    name = "orb"
    description = "ORB keypoints of the gray mosaic; LSH vote, windowed Hamming ratio-test matches, RANSAC similarity"
    Config = OrbConfig

    def features(self, gray):
        return normalize_gray(gray)

    def _detector(self, keypoints: int) -> cv2.ORB:
        c = self.config
        return cv2.ORB_create(nfeatures=keypoints, scaleFactor=c.scale_factor, nlevels=c.levels,
                              edgeThreshold=c.patch_size, patchSize=c.patch_size,
                              fastThreshold=c.fast_threshold)

    def _detect(self, image: np.ndarray, mask: np.ndarray, keypoints: int) -> tuple[Keypoints, np.ndarray]:
        """Keypoints (the image's border reflected beforehand) and their sizes."""
        pad = self.config.patch_size
        padded = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_REFLECT)
        padded_mask = cv2.copyMakeBorder(mask, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
        found, descriptors = self._detector(keypoints).detectAndCompute(padded, padded_mask)
        if descriptors is None or not found:
            found, descriptors = (), np.zeros((0, 32), np.uint8)
        kp = Keypoints(xy=np.array([k.pt for k in found], np.float32).reshape(-1, 2) - pad,
                       angle=np.array([k.angle for k in found], np.float32),
                       octave=np.array([k.octave for k in found], np.int16),
                       descriptors=descriptors)
        return kp, np.array([k.size for k in found], np.float32)

    def map_extras(self, result: MosaicResult, frame_size: tuple[int, int]) -> dict:
        mask = _covered(result.placements, frame_size, result.gray.shape)
        kp, size = self._detect(result.gray, mask, self.config.map_keypoints)
        return {"orb_xy": kp.xy, "orb_angle": kp.angle, "orb_size": size, "orb_octave": kp.octave,
                "orb_descriptors": kp.descriptors}

    def index(self, gmap: GroundMap) -> OrbIndex:
        """The map's keypoint index, built on first use and kept in ``gmap.cache``."""
        c = self.config
        key = ("orb_index", c.lsh_tables, c.lsh_key_bits, c.seed)
        if key not in gmap.cache:
            missing = {"orb_xy", "orb_angle", "orb_octave", "orb_descriptors"} - set(gmap.extras)
            if missing:
                raise UserError(f"map has no ORB keypoint {', '.join(sorted(missing))}; rebuild it with "
                                "`groundmap map build --method orb`")
            e = gmap.extras
            keypoints = Keypoints(e["orb_xy"], e["orb_angle"], e["orb_octave"], e["orb_descriptors"])
            gmap.cache[key] = OrbIndex(keypoints, tables=c.lsh_tables, key_bits=c.lsh_key_bits, seed=c.seed)
        return gmap.cache[key]

    def locate(self, gmap: GroundMap, image: np.ndarray, *, near=None, radius_px=None,
               candidates: int = 1) -> Estimate:
        """The answer alone is its candidate: a homography's inliers name one place."""
        return self._locate_one(gmap, image, near, radius_px).answer_as_candidates(candidates)

    def _locate_one(self, gmap: GroundMap, image: np.ndarray, near, radius_px) -> Estimate:
        """The pipeline of a keypoint fit and the inlier rule, in the prior's window or the vote's."""
        c = self.config
        self.check_map(gmap)
        prior = tracking_prior(near, radius_px)
        index = self.index(gmap)
        gray = self.query_gray(image)
        if gray is None or gray.shape[0] > gmap.shape[0] or gray.shape[1] > gmap.shape[1]:
            return Estimate.not_located()
        query = Query(gray, prior, gmap.shape, self._query_keypoints)
        if len(query.template) < c.min_inliers:
            return Estimate.not_located(reason=f"{len(query.template)} query keypoints, fewer than {c.min_inliers}")
        propose = VoteProposal(self, index) if prior is None else PriorProposal(prior)
        return LocatePipeline(OrbFit(index, c, gray.shape), InlierRule(c.min_inliers, c.max_scale_change),
                              propose=propose).locate(query)

    def _query_keypoints(self, gray: np.ndarray) -> Keypoints:
        image = np.clip(np.rint(gray), 0, 255).astype(np.uint8)
        return self._detect(image, np.full(image.shape, 255, np.uint8), self.config.query_keypoints)[0]

    def vote(self, index: OrbIndex, query: Keypoints, shape) -> list[tuple[float, float, float]]:
        """Windows ``(x_px, y_px, radius_px)`` around the best vote peaks for the query centre, best first."""
        c = self.config
        q, m = index.nearest(query, c.ratio)
        if len(q) < c.min_votes:
            return []
        centres = vote_centres(query.xy[q], query.angle[q], index.keypoints.xy[m], index.keypoints.angle[m], shape)
        h, w = shape
        bin_px = max(MIN_VOTE_BIN_PX, math.hypot(h, w) / 2.0 * math.sin(math.radians(c.angle_error_deg)))
        return vote_peaks(centres, bin_px, peaks=c.vote_peaks, min_votes=c.min_votes)


class VoteProposal:
    """Where to fit without a prior: the vote's windows (:meth:`Orb.vote`), best first."""

    nothing = ""

    def __init__(self, method: Orb, index: OrbIndex):
        self.method, self.index = method, index

    def windows(self, query) -> list[tuple[float, float, float]]:
        return self.method.vote(self.index, query.template, query.gray.shape)


class PriorProposal:
    """Where to fit with a tracking prior: its window alone."""

    nothing = ""

    def __init__(self, prior: tuple[float, float, float]):
        self.prior = prior

    def windows(self, query) -> list[tuple[float, float, float]]:
        return [self.prior]


class OrbFit:
    """A similarity fitted to the query's keypoints in a window (:class:`methods.core._protocol.InlierSearcher`).

    Parameters
    ----------
    index : OrbIndex
        The map's keypoints.
    config : OrbConfig
        Ratio test, RANSAC and seed.
    shape : (int, int)
        ``(H, W)`` of the query.
    """

    def __init__(self, index: OrbIndex, config: OrbConfig, shape: tuple[int, int]):
        self.index, self.config, self.shape = index, config, shape

    def fit(self, template: Keypoints, window) -> Match:
        """Match the query within the map area it covers when centred within ``window = (x, y, radius)``;
        fit a similarity; its inliers, scale and whether the centre falls in the window are the evidence."""
        c, index, query = self.config, self.index, template
        cx, cy, radius = window
        h, w = self.shape
        reach = radius + math.hypot(w, h) / 2.0
        area = (cx - reach, cy - reach, cx + reach, cy + reach)
        matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        src, dst = [], []
        for octave in np.unique(query.octave):
            candidates = index.in_window(octave, area)
            if len(candidates) < 2:
                continue
            rows = np.flatnonzero(query.octave == octave)
            for q, m in _ratio_pairs(matcher.knnMatch(query.descriptors[rows], index.keypoints.descriptors[candidates],
                                                      k=2), c.ratio):
                src.append(rows[q])
                dst.append(candidates[m])
        if len(src) < c.min_inliers:
            return Match.nothing(reason=f"{len(src)} keypoint matches, fewer than {c.min_inliers}")
        cv2.setRNGSeed(c.seed)
        transform, inliers = cv2.estimateAffinePartial2D(query.xy[src], index.keypoints.xy[dst], method=cv2.RANSAC,
                                                         ransacReprojThreshold=c.ransac_px,
                                                         maxIters=2000, confidence=0.995)
        count = int(inliers.sum()) if inliers is not None else 0
        score = count / len(src)
        if transform is None:
            return Match.nothing(score, reason="no similarity fits the keypoint matches")
        scale = math.hypot(transform[0, 0], transform[1, 0])
        x, y = transform @ np.array([(w - 1) / 2.0, (h - 1) / 2.0, 1.0])
        evidence = InlierEvidence(count, scale, max(abs(x - cx), abs(y - cy)) <= radius)
        yaw = math.atan2(transform[1, 0], transform[0, 0])
        return Match(float(x), float(y), yaw, score, count / (count + c.min_inliers), evidence)
