"""Locate a query at any heading: rotation-invariant keypoints propose, the method's own score decides.

The robust locate (:mod:`._robust`) finds a query turned by a few degrees at
the price of about one search; a kidnapped robot, or one whose odometry
heading is lost, may face any way. Searching the full circle that way would
take some sixty turned global searches. Instead:

1. *Propose*: SIFT keypoints are rotation invariant. The query's are matched
   to those of the map's gray mosaic (detected once per map and kept in its
   cache, :func:`map_keypoints`) by Lowe's ratio test, and every match votes
   for the query centre through the turn between the two keypoints (the
   vote of :mod:`methods.plugins._orb`); the densest vote peaks, each with the
   circular mean of its votes' turns, are the hypotheses ``(x, y, yaw)``.
   (ORB's keypoints proposed the true place for 96 of 100 queries at a
   uniform heading on the default floor, SIFT's for 100.)
2. *Verify*: around each hypothesis the map's features are turned into the
   query's axes (:func:`map_patch`) and the query is matched there with the
   Schwartz score over a small window (:func:`methods.core._scores.schwartz_scores`, the one score kernel);
   for orientation features the yaw left over is read from the phase of the
   match, as :func:`._yaw.tensor_yaw` does, and the query matched once more at it.

The answer is the best verified match. It only proposes the heading: the
robust locate then searches the whole map with the query turned back by it
(:meth:`methods.locate._robust.Locator.turned_searches`), and the located rule
decides on that search as on any other.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..core._peaks import find_peak
from ..core._scores import schwartz_scores
from ..core._votes import vote_centres, vote_peaks
from ._robust import TurnedMatch, overlapping_placements
from ._yaw import centre_weights

#: Vote peaks verified per query, best first.
HYPOTHESES = 4
#: Half-width (px) of the window searched around a hypothesis: a vote bin's uncertainty.
VERIFY_RADIUS_PX = 16
#: ... and around the refined yaw's second match.
POLISH_RADIUS_PX = 4
#: SIFT's contrast threshold: half OpenCV's default, for the low contrast of wood grain under a webcam.
SIFT_CONTRAST = 0.02
#: Lowe's ratio test of the nearest against the second-nearest descriptor.
RATIO = 0.8
#: A vote's turn is uncertain by a keypoint's orientation error (degrees); it sets the vote bins.
ANGLE_ERROR_DEG = 15.0
#: Fewest votes a peak needs.
MIN_VOTES = 2


@dataclass(frozen=True)
class Hypothesis:
    """A proposed place and heading: the query centre at ``(x, y)`` map px, turned by ``yaw``."""

    x: float
    y: float
    yaw: float
    votes: int


def _sift() -> cv2.SIFT:
    return cv2.SIFT_create(contrastThreshold=SIFT_CONTRAST)


class KeypointIndex:
    """SIFT keypoints of a map's gray mosaic and a FLANN kd-tree over their descriptors.

    Pickling (a map sent to calibration workers) keeps the keypoints; the tree
    is rebuilt on unpickling.
    """

    def __init__(self, xy: np.ndarray, angle: np.ndarray, descriptors: np.ndarray):
        self.xy, self.angle, self.descriptors = xy, angle, descriptors
        self._build()

    @classmethod
    def of_image(cls, image: np.ndarray, mask: np.ndarray | None = None) -> "KeypointIndex":
        found, descriptors = _sift().detectAndCompute(image, mask)
        if descriptors is None:
            found, descriptors = (), np.zeros((0, 128), np.float32)
        return cls(np.array([k.pt for k in found], np.float32).reshape(-1, 2),
                   np.array([k.angle for k in found], np.float32), descriptors)

    def _build(self) -> None:
        self._tree = None
        if len(self.descriptors) >= 2:
            self._tree = cv2.FlannBasedMatcher(dict(algorithm=1, trees=4), dict(checks=32))
            self._tree.add([self.descriptors])
            self._tree.train()

    def __len__(self) -> int:
        return len(self.xy)

    def __getstate__(self) -> dict:
        return {"xy": self.xy, "angle": self.angle, "descriptors": self.descriptors}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._build()

    def matches(self, query: "KeypointIndex") -> tuple[np.ndarray, np.ndarray]:
        """Ratio-test matches ``(query rows, map rows)`` of the query's keypoints among the map's."""
        if self._tree is None or len(query) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        pairs = [(a.queryIdx, a.trainIdx) for m in self._tree.knnMatch(query.descriptors, k=2) if len(m) == 2
                 for a, b in [m] if a.distance < RATIO * b.distance]
        return (np.array([q for q, _ in pairs], np.int64), np.array([t for _, t in pairs], np.int64))


def map_keypoints(gmap) -> KeypointIndex:
    """SIFT keypoints of the map's gray mosaic where frames cover it (kept in ``gmap.cache``)."""
    if "any_heading_keypoints" not in gmap.cache:
        mask = np.where(gmap.gray > 0, 255, 0).astype(np.uint8)
        gmap.cache["any_heading_keypoints"] = KeypointIndex.of_image(gmap.gray, mask)
    return gmap.cache["any_heading_keypoints"]


def hypotheses(index: KeypointIndex, gray: np.ndarray, *, count: int = HYPOTHESES) -> list[Hypothesis]:
    """The densest vote peaks of the query's keypoint matches, each with its votes' mean turn."""
    image = np.clip(np.rint(gray), 0, 255).astype(np.uint8)
    query = KeypointIndex.of_image(image)
    q, m = index.matches(query)
    if len(q) < MIN_VOTES:
        return []
    centres = vote_centres(query.xy[q], query.angle[q], index.xy[m], index.angle[m], gray.shape)
    turns = np.radians(index.angle[m].astype(np.float64) - query.angle[q])
    h, w = gray.shape
    bin_px = max(8.0, math.hypot(h, w) / 2.0 * math.sin(math.radians(ANGLE_ERROR_DEG)))
    out = []
    for x, y, radius in vote_peaks(centres, bin_px, peaks=count, min_votes=MIN_VOTES):
        near = np.hypot(centres[:, 0] - x, centres[:, 1] - y) <= 1.5 * radius
        out.append(Hypothesis(x, y, float(np.angle(np.exp(1j * turns[near]).mean())), int(near.sum())))
    return out


def map_patch(features: np.ndarray, centre: tuple[float, float], yaw: float, shape: tuple[int, int]) -> np.ndarray:
    """The map's features around ``centre`` in the axes of a query turned by ``yaw``: patch pixel ``p``
    shows the map at ``centre + R(yaw)(p − c_p)`` (pixels moved; the complex score ignores the phase)."""
    ph, pw = shape
    c, s = math.cos(yaw), math.sin(yaw)
    rotation = np.array([[c, -s], [s, c]])
    cp = np.array([(pw - 1) / 2.0, (ph - 1) / 2.0])
    m = np.hstack([rotation, (np.asarray(centre) - rotation @ cp)[:, None]])
    if np.iscomplexobj(features):
        pairs = np.ascontiguousarray(features, np.complex64).view(np.float32).reshape(*features.shape, 2)
        out = cv2.warpAffine(pairs, m, (pw, ph), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return np.ascontiguousarray(out).view(np.complex64)[..., 0]
    return cv2.warpAffine(np.asarray(features, np.float32), m, (pw, ph),
                          flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT)


def _match_near(features: np.ndarray, template: np.ndarray, centre: tuple[float, float], yaw: float,
                radius: int):
    """The template searched ± ``radius`` px around ``centre`` in the map turned to ``yaw``: the match,
    the turned patch and the peak in it, or None when nothing scores."""
    h, w = template.shape
    patch = map_patch(features, centre, yaw, (h + 2 * radius, w + 2 * radius))
    peak = find_peak(schwartz_scores(patch, template))
    if peak.score <= 0.0:
        return None
    # the template's centre in patch pixels, relative to the patch centre, back into map axes
    du, dv = peak.x - radius, peak.y - radius
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = centre[0] + c * du - s * dv, centre[1] + s * du + c * dv
    return TurnedMatch(x, y, yaw, 1.0, float(peak.score), float(peak.second)), patch, peak


def _phase_yaw(patch: np.ndarray, template: np.ndarray, peak, near_yaw: float) -> float:
    """The query's yaw from the phase of the match (orientation features: mod 180°, the branch near
    ``near_yaw``)."""
    h, w = template.shape
    window = patch[peak.iy:peak.iy + h, peak.ix:peak.ix + w]
    if window.shape != template.shape:
        return near_yaw
    total = 0.5 * float(np.angle(np.vdot(template * _weights(h, w), window)))
    return near_yaw + float(np.angle(np.exp(2j * (total - near_yaw)))) / 2.0


@functools.lru_cache(maxsize=8)
def _weights(h: int, w: int) -> np.ndarray:
    return centre_weights((h, w)).astype(np.float32)


def locate_any_heading(features, map_features: np.ndarray, gmap, gray: np.ndarray, *, phase_yaw: bool,
                       away_from: tuple[float, float] | None = None) -> TurnedMatch | None:
    """The best verified hypothesis for a query at any heading, or None when none verifies.

    Parameters
    ----------
    features : callable
        The method's ``features(gray)``.
    map_features : ndarray
        The map's feature image.
    gmap : GroundMap
        For its gray mosaic and cache (:func:`map_keypoints`).
    gray : ndarray
        float32 gray query.
    phase_yaw : bool
        The features' phase is ``arg I20``: refine the yaw from it, else by a
        parabola over ±2°.
    away_from : (float, float), optional
        A null sample's true centre: hypotheses and answers overlapping it are ignored.
    """
    template = features(gray)
    index = map_keypoints(gmap)
    best = None
    h, w = gray.shape
    exclude = None if away_from is None else overlapping_placements(away_from, (h, w))

    def excluded(x: float, y: float) -> bool:
        if exclude is None:
            return False
        left, top = x - (w - 1) / 2.0, y - (h - 1) / 2.0
        return exclude[0] <= left <= exclude[2] and exclude[1] <= top <= exclude[3]

    for hyp in hypotheses(index, gray):
        if excluded(hyp.x, hyp.y):
            continue
        first = _match_near(map_features, template, (hyp.x, hyp.y), hyp.yaw, VERIFY_RADIUS_PX)
        if first is None:
            continue
        match, patch, peak = first
        if phase_yaw:
            yaws = [_phase_yaw(patch, template, peak, hyp.yaw)]
        else:
            yaws = [hyp.yaw + math.radians(d) for d in (-2.0, 2.0)]
        for yaw in yaws:
            again = _match_near(map_features, template, (match.x_px, match.y_px), yaw, POLISH_RADIUS_PX)
            if again is not None and again[0].score > match.score:
                match = again[0]
        if excluded(match.x_px, match.y_px):
            continue
        if best is None or match.score > best.score:
            best = match
    return best
