"""Track a robot on the map with a small bank of hypotheses, odometry between frames, map matches to correct.

Why a bank of hypotheses and not a particle filter: a map match is sharp (a
fraction of a pixel) and costs about a millisecond per place, so what the
tracker must represent is a handful of distinct places (the true one and the
copies of a repeated floor), each known to a pixel, not a smooth spread.
A particle filter would spend hundreds of particles to describe each of
those peaks and still need a match per cluster; a Kalman filter per
hypothesis describes each with three numbers and a covariance, and the
bank's size is the number of places the map cannot yet tell apart.

Each frame (:meth:`HypothesisTracker.step`):

1. every hypothesis is moved by the camera's motion (odometry, or the
   picture's own shift) and its covariance grows by the motion's noise;
2. the frame, turned back by the hypothesis's yaw, is matched in a window
   of three standard deviations around it (``Method.locate(near=…,
   radius_px=…)``); a match off the window's edge that scores at least
   :data:`CONFIRM_RATIO` of the hypothesis's best match so far, or that the
   located rule calls ``located`` and scores at least :data:`LOCATED_RATIO`
   of it, confirms and corrects it, otherwise it misses (a window holds a
   few hundred placements, not the whole map's); a hypothesis whose
   matches over the last second moved it off its odometry by more than the
   odometry's noise (:attr:`Hypothesis.disagreement`: a partial copy, a
   peak of chance) misses too, however well they score;
   the window is one small correlation (:mod:`._window`), of the part of the
   crop that lies on the map; a hypothesis with too little of its view on
   the map is carried by the motion alone,
   neither confirmed nor missed, so that a robot that leaves the map for a
   while is found again where its odometry says (no global search runs
   meanwhile, and it remains a rival to any other place);
3. when no hypothesis is confirmed (a kidnap: the odometry saw nothing and
   the picture no longer matches), the map is searched globally at once,
   and every :data:`GLOBAL_EVERY` frames while no hypothesis is anchored.
   Hypotheses are born **only** of the located rule's verdicts: a
   ``located`` answer gives one, *anchored* (the rule found its place
   unique in the whole map); an ``ambiguous`` answer gives one per place
   that stands out (the copies of a repeated floor), none anchored;
   ``not_found`` and ``window_edge`` give none. A turned robot is searched
   at the predicted yaw first, then at yaws around it, a few per frame;
4. hypotheses that missed :data:`MAX_MISSES` frames in a row are dropped; a
   hypothesis born ambiguous becomes anchored once driving has refuted every
   place born with it while it kept matching.

The answer is the hypothesis confirmed longest. It is **confident** only
when exactly one hypothesis explains the recent frames: it is anchored, was
confirmed in this frame and :data:`MIN_SUPPORT` frames in a row, and no
other hypothesis was confirmed in the last :data:`MIN_SUPPORT` frames. Only
then does the estimate carry the verdict ``located`` (the pose a consumer may
use); while two places explain the frames it is ``ambiguous`` with both as
candidates, otherwise ``not_found`` — the hypotheses are listed either way.
The covariance is the answer's Kalman filter's. With no hypothesis left the
tracker is **lost** and reports no pose until a global search finds one.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from .. import Estimate, GroundMap, Method
from .._estimate import Candidate
from ..core._features import to_gray
from ..locate._any_heading import map_keypoints
from ._budget import MismatchWatch, SearchBudget
from ._hypotheses import Hypothesis
from ._motion import Motion, OdometryMotion, VisualMotion
from ._tracker import GLOBAL, LOST, PREDICTED, TRACK, Step
from ._trust import WindowTrust
from ._window import Part, enough_on_map, mapped_part, unmapped_table, window_match

#: A windowed match scoring at least this share of the hypothesis's best match confirms it: a
#: window that misses the true place still has a best peak, but far below a true match (on the
#: default floor true matches score ~0.99, the best of a window missing them ~0.55-0.7).
CONFIRM_RATIO = 0.9
#: A hypothesis not confirmed this many frames in a row is dropped...
MAX_MISSES = 3
#: ... and one carried off the map (neither confirmed nor refuted) this many (5 s at 30 Hz: the
#: odometry's 4 % over 1.5 m at 0.3 m/s, 60 mm, still fits the largest window at 1.25 mm/px).
MAX_COAST = 150
#: A windowed match the located rule calls located confirms from this share of the hypothesis's best.
LOCATED_RATIO = 0.75
#: The last of the places an ambiguous answer gave is anchored only while its matches score at least
#: this share of its birth's: the true place explains the view as well as when it was found (0.95-1.0
#: on the laminate and default drives), a look-alike left over when the true place was not among them
#: less well (0.90 for a blurred picture of another floor, whose grain matched the laminate's everywhere).
SURVIVOR_RATIO = 0.95
#: When a windowed match confirms a hypothesis (:class:`methods.tracking._trust.WindowTrust`).
CONFIRMS = WindowTrust(CONFIRM_RATIO, located_ratio=LOCATED_RATIO)
#: Frames in a row a hypothesis must be confirmed before its pose is called confident.
MIN_SUPPORT = 3
#: The window is this many standard deviations of the hypothesis's position...
WINDOW_SIGMAS = 3.0
#: ... plus this margin (px; the answer must lie off the window's edge), within these bounds.
WINDOW_MARGIN_PX = 2.0
MIN_WINDOW_PX = 3.0
MAX_WINDOW_PX = 64.0
#: Two hypotheses closer than this (px) are one.
MERGE_PX = 6.0
#: The bank holds at most this many hypotheses (the best-confirmed are kept).
MAX_HYPOTHESES = 8
#: A hypothesis born of a global search is placed to about a pixel (the search's sub-pixel peak,
#: with the residual turn not yet corrected).
BORN_SIGMA_PX = 1.0
#: Candidates asked of a global search.
CANDIDATES = 4
#: A lost tracker searches the map at yaws this far apart (the method's own yaw search covers
#: a few degrees either side of the turn it is given)...
YAW_STEP = math.radians(8.0)
#: ... at most this many global searches a frame (a lost robot still answers every frame).
SEARCHES_PER_FRAME = 3
#: While no hypothesis is anchored, the map is searched globally every this many frames (a place
#: born ambiguous, or carried through a span off the map, is checked against the whole map).
GLOBAL_EVERY = 10


def turned_crop(gray: np.ndarray, yaw: float, shape: tuple[int, int]) -> np.ndarray:
    """The centre of ``gray`` resampled along the map's axes, for a picture whose axes lie at ``yaw``.

    Crop pixel (a, b) (offsets from its centre) shows image point
    ``centre + R(−yaw)·(a, b)``: the floor as the map holds it, so that the
    method need only find a small residual turn.
    """
    h, w = shape
    c, s = math.cos(yaw), math.sin(yaw)
    cx, cy = (gray.shape[1] - 1) / 2, (gray.shape[0] - 1) / 2
    a0, b0 = (w - 1) / 2, (h - 1) / 2
    warp = np.array([[c, s, cx - c * a0 - s * b0], [-s, c, cy + s * a0 - c * b0]])
    return cv2.warpAffine(gray, warp, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REPLICATE)


class TurnedCrops:
    """A frame's turned crops (:func:`turned_crop`), each yaw resampled once however many hypotheses
    and searches ask for it."""

    def __init__(self, gray: np.ndarray, shape: tuple[int, int]):
        self.gray, self.shape, self._made = gray, shape, {}

    def get(self, yaw: float) -> np.ndarray:
        if yaw not in self._made:
            self._made[yaw] = turned_crop(self.gray, yaw, self.shape)
        return self._made[yaw]


def crop_shape(frame_shape: tuple[int, int]) -> tuple[int, int]:
    """The largest 3:4 crop (multiples of 8 px) that stays inside the frame at any turn."""
    diagonal = min(frame_shape[:2])
    h = int(diagonal * 3 / 5) // 8 * 8
    return h, h * 4 // 3


class HypothesisTracker:
    """Follow a camera over a map under several hypotheses (see the module docstring).

    Parameters
    ----------
    method : Method
        The method that built ``gmap``.
    gmap : GroundMap
    motion : OdometryMotion or VisualMotion, optional
        Where the motion between frames comes from; default the frames' own
        shift (:class:`VisualMotion`).
    candidates : int
        Distinct places asked of a global search (``Estimate.candidates``).
    """

    def __init__(self, method: Method, gmap: GroundMap, *, motion: OdometryMotion | VisualMotion | None = None,
                 candidates: int = CANDIDATES):
        method.check_map(gmap)
        self.method, self.gmap = method, gmap
        self.motion = motion if motion is not None else VisualMotion(gmap.mm_per_px)
        self.candidates = int(candidates)
        self.px_per_m = 1000.0 / gmap.mm_per_px
        self.hypotheses: list[Hypothesis] = []
        self.frame = 0
        self._sweep = 0            # yaws of the global sweep tried since the last relocalisation
        self._sweep_yaw = 0.0      # the yaw the sweep is centred on
        self._turn_rate = 0.0      # rad per frame, carried on when the motion measures no turn
        self._last_global = 0      # frame of the last global search
        consistency = (gmap.meta.get("mosaic") or {}).get("consistency") or {}
        self.mosaic_var_px = float(consistency.get("rms_residual_px") or 0.0) ** 2 / 2.0
        self.budget = SearchBudget()   # global searches within the camera's time
        self.watch = MismatchWatch()   # one warning when nothing is ever located

    def prepare(self) -> None:
        """Build the map's search caches now (the searcher's spectra; the any-heading keypoints), so the
        first frame that needs them is not held up by minutes of one-off work."""
        h, w = crop_shape(self.gmap.frame_size)
        self.method.locate(self.gmap, np.ascontiguousarray(self.gmap.gray[:h, :w]))
        if not self.gmap.is_tiled():
            unmapped_table(self.gmap)
        if self.method.any_heading_search(self.gmap):
            map_keypoints(self.gmap)

    def expects_global(self, ahead: int) -> bool:
        """Never known ahead (a miss is seen only when its window is searched): no search workers."""
        return False

    def step(self, image: np.ndarray, stamp_ns: int, searched=None) -> Step:
        """Answer one frame stamped ``stamp_ns`` (``searched`` is not used: see :meth:`expects_global`)."""
        gray = to_gray(image) if image.ndim == 3 else image
        motion = self.motion.step(int(stamp_ns), gray)
        if motion is not None and not motion.measured_yaw:
            motion = Motion(motion.du_m, motion.dv_m, self._turn_rate, False)
        shape = crop_shape(gray.shape)
        crops = TurnedCrops(gray, shape)
        spent = 0.0
        confirmed: list[Hypothesis] = []
        windows: dict[int, float] = {}
        prior, coasting = None, False
        for h in self.hypotheses:
            if motion is not None:
                h.predict(motion, self.motion.noise, self.px_per_m)
            prior = prior or (h.x, h.y)
            radius = min(max(WINDOW_SIGMAS * h.sigma_px + WINDOW_MARGIN_PX, MIN_WINDOW_PX), MAX_WINDOW_PX)
            part = self._on_map(h, shape, radius)
            if part is None:
                h.coast()
                coasting = True
                continue
            windows[id(h)] = radius
            start = time.perf_counter()
            found = window_match(self.method, self.gmap, crops.get(h.yaw), (h.x, h.y), radius, part)
            spent += time.perf_counter() - start
            if self._confirms(h, found, radius):
                if motion is not None and not motion.measured_yaw and h is self.hypotheses[0]:
                    self._turn_rate += found.yaw   # the turn the carried rate missed
                h.correct(found.x_px, found.y_px, h.yaw + found.yaw, found.score, self.frame)
            if h.last_confirmed == self.frame and not h.refuted:
                confirmed.append(h)
            else:   # no match, or matches that wander off the odometry: a place that only resembles the view
                h.miss()
        born, searches, answers = [], 0, []
        unanchored = not any(h.anchored for h in self.hypotheses)
        # no search while a hypothesis is carried off the map: there is nothing of the map to find
        due = not confirmed or (unanchored and self.frame - self._last_global >= GLOBAL_EVERY)
        self.budget.tick(int(stamp_ns))
        if due and not coasting and self.budget.allows():
            born, answers, seconds = self._relocalise(crops, sweep=not confirmed)
            searches = len(answers)
            spent += seconds
        self.watch.frame(int(stamp_ns), bool(confirmed or born or coasting), answers)
        self.hypotheses = self._pruned(self.hypotheses + born)
        self._anchor_survivors()
        self.frame += 1
        return self._answer(confirmed, born, windows, spent, searches, prior)

    @staticmethod
    def _confirms(h: Hypothesis, found: Estimate, radius: float) -> bool:
        """Whether a windowed match bears the hypothesis out: not on the window's edge, scoring as well as
        its earlier matches, or located by the rule and not far below them (a window holds a few hundred
        placements: a place that stands out among them is no proof on its own, as after a kidnap)."""
        return CONFIRMS.trusts(found, (h.x, h.y), radius, h.best_score)

    def _on_map(self, h: Hypothesis, shape, radius: float) -> Part | None:
        """The part of the crop of ``h`` on the map at every placement of its window, or None when too
        little is left to confirm or refute it (:func:`methods.tracking._window.enough_on_map`)."""
        part = mapped_part(self.gmap, shape, (h.x, h.y), radius)
        return part if enough_on_map(part, shape) else None

    def _relocalise(self, crops: "TurnedCrops", *, sweep: bool) -> tuple[list[Hypothesis], list[Estimate], float]:
        """Global searches: with ``sweep`` (nothing confirmed) at the yaws of the sweep, the predicted yaw
        first, then around it, until one gives a hypothesis or the budget is spent; otherwise one search
        at the answer's yaw. Returns the hypotheses born, the answers and the seconds."""
        self._last_global = self.frame
        if (self._sweep == 0 or not sweep) and self.hypotheses:
            self._sweep_yaw = self.hypotheses[0].yaw
        born, spent, answers = [], 0.0, []
        while len(answers) < (SEARCHES_PER_FRAME if sweep else 1) and not born and self.budget.allows():
            k = self._sweep if sweep else 0
            yaw = self._sweep_yaw + (k + 1) // 2 * YAW_STEP * (1 if k % 2 else -1)
            if sweep:
                self._sweep = 0 if (k + 2) // 2 * YAW_STEP > math.pi else k + 1
            start = time.perf_counter()
            found = self.method.locate(self.gmap, crops.get(yaw), candidates=self.candidates)
            if found.verdict == "located":
                found = self._half_turned(crops, yaw, found)
            took = time.perf_counter() - start
            spent += took
            self.budget.spend(took)
            answers.append(found)
            born = self._born(found, yaw)
        if born and sweep:
            self._sweep = 0
        return born, answers, spent

    def _half_turned(self, crops: "TurnedCrops", yaw: float, found: Estimate) -> Estimate:
        """A located answer at ``yaw``, held against the same view searched half a turn away.

        A floor of prints (laminate boards, tiles) holds copies laid the other way round: searched at a
        heading half a turn from the robot's, the view matches such a copy as well as its own place at
        the right heading, and its own place not at all, so the search calls the copy located. When the
        view turned by π stands out too, elsewhere, scoring like the answer (:data:`CONFIRM_RATIO` of
        it), both headings' places are the answer: ambiguous (driving tells them apart,
        :meth:`_anchor_survivors`).
        """
        turned = self.method.locate(self.gmap, crops.get(yaw + math.pi), candidates=self.candidates)
        if turned.verdict == "located":
            others = [Candidate(turned.x_px, turned.y_px, turned.yaw, turned.score, True, turned.chance)]
        elif turned.verdict == "ambiguous":
            others = list(turned.candidates)
        else:
            return found
        others = [Candidate(c.x_px, c.y_px, c.yaw + math.pi, c.score, True, c.chance) for c in others
                  if math.hypot(c.x_px - found.x_px, c.y_px - found.y_px) > MERGE_PX
                  and c.score >= CONFIRM_RATIO * found.score]   # a copy explains the view as well
        if not others:
            return found
        first = Candidate(found.x_px, found.y_px, found.yaw, found.score, True, found.chance)
        return Estimate(found.x_px, found.y_px, found.yaw, found.score, found.confidence, verdict="ambiguous",
                        reason=f"{found.reason}; half a turn away the view stands out too, elsewhere",
                        chance=found.chance, candidates=(first, *others))

    def _born(self, found: Estimate, yaw: float) -> list[Hypothesis]:
        """The hypotheses a global answer gives: its place when located (anchored), the places that
        stand out when ambiguous (none anchored), none otherwise."""
        if found.verdict == "located":
            places = [Candidate(found.x_px, found.y_px, found.yaw, found.score, True, found.chance)]
        elif found.verdict == "ambiguous":
            places = list(found.candidates)
        else:
            return []
        anchored = found.verdict == "located"
        family = self.frame if not anchored else -1
        born = []
        for c in places:
            born.append(Hypothesis(c.x_px, c.y_px, yaw + c.yaw, born=self.frame, score=c.score, best_score=c.score,
                                   support=1, anchored=anchored, family=family,
                                   last_confirmed=self.frame).born_at(BORN_SIGMA_PX))
        return born

    def _anchor_survivors(self) -> None:
        """A place born ambiguous whose every sibling driving has refuted, while it kept matching as well
        as at its birth (:data:`SURVIVOR_RATIO`), is the one place left that explains the frames: anchored."""
        for h in self.hypotheses:
            if (not h.anchored and h.family >= 0 and h.support >= MIN_SUPPORT
                    and h.score >= SURVIVOR_RATIO * h.best_score
                    and not any(o is not h and o.family == h.family for o in self.hypotheses)
                    and self.frame - h.family >= MIN_SUPPORT):
                h.anchored = True

    def _pruned(self, hypotheses: list[Hypothesis]) -> list[Hypothesis]:
        """Drop the hypotheses that missed too often, merge those at one place, keep the best few."""
        alive = [h for h in hypotheses if h.misses < MAX_MISSES and h.coasted < MAX_COAST]
        alive.sort(key=lambda h: (-h.support, h.misses, -h.score))
        kept: list[Hypothesis] = []
        for h in alive:
            same = next((k for k in kept if h.distance_px(k) <= MERGE_PX), None)
            if same is None:
                kept.append(h)
            elif h.anchored and not same.anchored:   # one place: what is known of it is kept
                same.anchored, same.family = True, -1
        return kept[:MAX_HYPOTHESES]

    def _published(self, h: Hypothesis) -> np.ndarray:
        """The covariance published for ``h``: its filter's scaled by how its matches behaved
        (:meth:`Hypothesis.published_covariance`), plus the mosaic's own error between frames (the RMS
        residual of its pair offsets, per axis), which no match can see."""
        cov = h.published_covariance()
        cov[:2, :2] += np.eye(2) * self.mosaic_var_px
        return cov

    def _answer(self, confirmed, born, windows, spent, searches, prior) -> Step:
        listed = tuple((h.x, h.y, h.yaw, h.support) for h in self.hypotheses)
        if not self.hypotheses:
            return Step(Estimate.not_located(reason="no hypothesis left"), LOST, searches > 0, prior, spent,
                        None, covariance=None, confident=False, hypotheses=listed)
        best = self.hypotheses[0]
        recent = [h for h in self.hypotheses if self.frame - 1 - h.last_confirmed < MIN_SUPPORT or h.coasted]
        rivals = [h for h in recent if h is not best and h.distance_px(best) > MERGE_PX]
        is_confirmed = any(best is c for c in confirmed)
        confident = is_confirmed and best.anchored and best.support >= MIN_SUPPORT and not rivals
        mode = TRACK if is_confirmed else GLOBAL if any(best is b for b in born) else PREDICTED
        candidates = tuple(Candidate(h.x, h.y, h.yaw, h.score, False) for h in [best, *rivals])
        if confident:
            verdict, reason = "located", "the one hypothesis that explains the recent frames"
        elif rivals:
            verdict, reason = "ambiguous", f"{len(rivals) + 1} places explain the recent frames"
        else:
            verdict, reason = "not_found", ("not yet confirmed against the whole map" if not best.anchored
                                            else "not confirmed in this frame")
        estimate = Estimate(best.x, best.y, best.yaw, best.score, 1.0 / (len(rivals) + 1), verdict=verdict,
                            reason=reason, chance=0.0 if confident else 1.0, candidates=candidates)
        return Step(estimate, mode, searches > 0 and bool(windows), prior, spent, windows.get(id(best)),
                    covariance=self._published(best), confident=confident, hypotheses=listed)
