"""Follow a sequence of frames through a map, searching near the last answer.

A robot that knows where it was a frame ago need not search the whole map.
:class:`Tracker` predicts where the frame lies (the last estimate moved on by
the last velocity when ``predict``) and searches, in this order,

1. a *tracking window* around the prediction, sized from the motion: twice
   the largest recent prediction error plus a margin, at most ``radius_px``
   (when the motion asks more, straight to 3),
2. a *wide window* of ``wide_radius_px``, searched coarse-to-fine, for a
   jump out of the tracking window,
3. the whole map,

and takes the first answer to be trusted: a place claimed, a confidence of
at least ``min_confidence``, not on the window's edge (the true place most
likely lies beyond it), and a score of at least ``min_score_ratio`` times the
previous answer's. The last test matters because a window that misses the
true place still has a best peak, and among a few thousand placements that
peak can stand out from the next one (a fair confidence) while scoring far
below a true match.

:func:`methods.tracking._run.run_track` drives a tracker over frames;
:class:`methods.tracking._writer.TrackWriter` writes its answers to MCAP.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ...errors import UserError
from .. import Estimate, GroundMap, Method
from ._trust import EDGE_PX, WindowTrust

#: The largest tracking window (half-size, map px); larger motion goes to the wide window.
DEFAULT_RADIUS_PX = 48.0
#: The wide window: 320 mm at 1.25 mm/px, several frames of a fast robot or a few dropped frames.
DEFAULT_WIDE_RADIUS_PX = 256.0
#: The tracking window is this many times the largest recent prediction error (the error of a
#: constant-velocity prediction can double from one frame to the next: a robot brakes or turns)...
MOTION_GROWTH = 2.0
#: ... plus this margin (px): sub-pixel jitter, and room for the answer off the window's edge.
MOTION_MARGIN_PX = 4.0
#: The smallest tracking window (half-size, px).
MIN_RADIUS_PX = 8.0
#: How many recent prediction errors size the tracking window.
MOTION_MEMORY = 4
#: Suits the default method on the default dataset: windows holding the true place gave
#: confidences above 0.14 (5th percentile), windows missing it below 0.06 (95th percentile).
DEFAULT_MIN_CONFIDENCE = 0.1
#: A windowed answer scoring below this share of the previous answer's score is a miss: on the
#: default dataset true matches of the default method score ~0.95, the best of a window
#: missing the true place ~0.55 (0.70 at the 95th percentile).
DEFAULT_MIN_SCORE_RATIO = 0.8
TRACK, WIDE, GLOBAL = "track", "wide", "global"
#: Modes of :class:`methods.tracking._bank.HypothesisTracker` only: the answer's hypothesis was
#: carried by the motion alone this frame, or no hypothesis is left (no pose reported).
PREDICTED, LOST = "predicted", "lost"


@dataclass(frozen=True)
class Step:
    """What the tracker did for one frame.

    Attributes
    ----------
    estimate : Estimate
        The answer used.
    mode : {"track", "wide", "global"}
        Which search gave ``estimate``: the tracking window, the wide window
        or the whole map.
    fallback : bool
        A window was searched and its answer rejected before this one.
    prior : (float, float) or None
        The predicted place (centre of the windows), map pixels.
    seconds : float
        Time spent in ``locate`` for this frame.
    radius_px : float or None
        Half-size of the first window searched (None: the whole map first).
    covariance : ndarray (3, 3) or None
        Of ``(x_px, y_px, yaw)`` (px², px·rad, rad²), when the tracker keeps one.
    confident : bool
        Whether the tracker vouches for the answer: for :class:`Tracker`, that
        it is located; :class:`methods.tracking._bank.HypothesisTracker` also
        asks that no copy of the place is still in the running.
    hypotheses : tuple of (x_px, y_px, yaw, support)
        The places still considered (the answer's first), when the tracker keeps several.
    """

    estimate: Estimate
    mode: str
    fallback: bool
    prior: tuple[float, float] | None
    seconds: float
    radius_px: float | None = None
    covariance: np.ndarray | None = field(default=None, compare=False)
    confident: bool | None = None
    hypotheses: tuple = ()

    def __post_init__(self):
        if self.confident is None:
            object.__setattr__(self, "confident", bool(self.estimate.located))


class Tracker:
    """Locate frame after frame near a prediction, widening the search only when it must.

    Parameters
    ----------
    method : Method
        The method that built ``gmap``.
    gmap : GroundMap
    radius_px : float
        Largest half-size of the tracking window, map pixels. The window is
        sized from the motion (:meth:`window_radius`); until two frames have
        been located in a row it is this size.
    min_confidence : float
        A windowed answer below this confidence is rejected.
    min_score_ratio : float
        So is a windowed answer scoring below this share of the previous
        answer's score.
    predict : bool
        Move the prior on by the last velocity (map px per ns of stamp) when
        the two previous frames were both located.
    wide_radius_px : float
        Half-size of the wide window searched when the tracking window's
        answer is rejected; 0 goes straight to the whole map.
    """

    def __init__(self, method: Method, gmap: GroundMap, *, radius_px: float = DEFAULT_RADIUS_PX,
                 min_confidence: float = DEFAULT_MIN_CONFIDENCE,
                 min_score_ratio: float = DEFAULT_MIN_SCORE_RATIO, predict: bool = True,
                 wide_radius_px: float = DEFAULT_WIDE_RADIUS_PX):
        if not (math.isfinite(radius_px) and radius_px >= 2 * EDGE_PX):
            raise UserError(f"--radius-px {radius_px}: need a search radius of at least {2 * EDGE_PX:g} px")
        if not (math.isfinite(wide_radius_px) and (wide_radius_px == 0 or wide_radius_px > radius_px)):
            raise UserError(f"--wide-radius-px {wide_radius_px}: need 0 (no wide window) or more than "
                            f"--radius-px ({radius_px:g})")
        for option, value in (("--min-confidence", min_confidence), ("--min-score-ratio", min_score_ratio)):
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                raise UserError(f"{option} {value}: need a number in [0, 1]")
        method.check_map(gmap)
        self.method, self.gmap = method, gmap
        self.radius_px, self.wide_radius_px, self.predict = float(radius_px), float(wide_radius_px), predict
        self.min_confidence, self.min_score_ratio = float(min_confidence), float(min_score_ratio)
        self.trust = WindowTrust(self.min_score_ratio, min_confidence=self.min_confidence, located=True)
        self._history: deque[tuple[int, float, float]] = deque(maxlen=2)   # (stamp_ns, x_px, y_px)
        self._errors: deque[float] = deque(maxlen=MOTION_MEMORY)           # recent prediction errors, px
        self._last_score: float | None = None
        self._modelled = False   # the last prior came from the model that predicts the next one

    def prior(self, stamp_ns: int) -> tuple[float, float] | None:
        """Where to search first for a frame stamped ``stamp_ns``; None means the whole map."""
        self._modelled = not self.predict
        if not self._history:
            return None
        t1, x1, y1 = self._history[-1]
        if self.predict and len(self._history) == 2:
            t0, x0, y0 = self._history[0]
            if t1 > t0:
                self._modelled = True
                ahead = (stamp_ns - t1) / (t1 - t0)
                return x1 + (x1 - x0) * ahead, y1 + (y1 - y0) * ahead
        return x1, y1

    @staticmethod
    def radius_for(error_px: float) -> float:
        """The tracking window for a largest recent prediction error (px): growth × error + margin."""
        return max(MIN_RADIUS_PX, MOTION_GROWTH * float(error_px) + MOTION_MARGIN_PX)

    def window_radius(self) -> float:
        """Half-size the motion asks of the tracking window: :meth:`radius_for` the largest of the
        last :data:`MOTION_MEMORY` prediction errors, or ``radius_px`` while the motion is unknown.
        More than ``radius_px`` means the tracking window is skipped.

        Only errors of the prediction in use count: with ``predict``, those of
        constant-velocity priors (a frame predicted without a velocity, just
        after a global search, measures the motion, not the prediction).
        """
        return self.radius_for(max(self._errors)) if self._errors else self.radius_px

    def trusted(self, estimate: Estimate, prior: tuple[float, float], radius_px: float | None = None) -> bool:
        """Whether a windowed answer stands: located, confident, scoring like the last, not on the edge
        (:class:`methods.tracking._trust.WindowTrust`). ``radius_px`` is the window's (default: the
        largest tracking window)."""
        radius = self.radius_px if radius_px is None else radius_px
        return self.trust.trusts(estimate, prior, radius, self._last_score)

    def windows(self) -> list[tuple[str, float]]:
        """The windows to try before the whole map, ``(mode, radius_px)`` in order.

        While the motion is predictable (:meth:`window_radius` within
        ``radius_px``): the tracking window, then the wide window for a
        sudden jump. Otherwise none: when recent frames jumped by more than a
        tracking window holds, a window wide enough costs about what the
        whole map does (the reduced-map stage of the search is a small part
        of it) and would often need the whole-map search after it anyway.
        """
        need = self.window_radius()
        if need > self.radius_px:
            return []
        return [(TRACK, need)] + ([(WIDE, self.wide_radius_px)] if self.wide_radius_px > 0 else [])

    def expects_global(self, ahead: int) -> bool:
        """Whether the frame after ``ahead`` frames not yet answered will be searched in the whole map.

        Its tracking window is skipped (:meth:`windows`) when the largest
        prediction error still remembered by then asks for more than
        ``radius_px``; each frame before it adds at most one error, so the
        last ``MOTION_MEMORY − ahead`` errors known now are still remembered.
        Certain for ``ahead`` ≤ 1; further ahead a frame in between that is
        not located clears the memory, and :meth:`step` then drops the
        whole-map answer it was given.
        """
        keep = MOTION_MEMORY - ahead
        recent = list(self._errors)[-keep:] if keep > 0 else []
        return bool(recent) and self.radius_for(max(recent)) > self.radius_px

    def step(self, image: np.ndarray, stamp_ns: int,
             searched: Callable[[], tuple[Estimate, float]] | None = None) -> Step:
        """Locate one frame: in the windows around the prediction, else (or without one) in the whole map.

        ``searched()`` gives the frame's whole-map answer and the seconds it
        took, found ahead (:mod:`methods.tracking._pool`; it may wait for it). It
        stands in for the whole-map search only where one is made, so the
        steps are the same without it.
        """
        start = time.perf_counter()
        prior = self.prior(stamp_ns)
        estimate, mode, tried = None, GLOBAL, False
        windows = self.windows() if prior is not None else []
        for name, radius in windows:
            windowed = self.method.locate(self.gmap, image, near=prior, radius_px=radius)
            if self.trusted(windowed, prior, radius):
                estimate, mode = windowed, name
                break
            tried = True
        if estimate is None and searched is not None:
            estimate, searched_s = searched()   # found ahead: the step took the search's time, not the wait's
            start = time.perf_counter() - searched_s
        elif estimate is None:
            # The velocity stays: after a jump it is wrong for one frame (one more wide search),
            # but fast motion that outran the window is caught on the next frame.
            estimate = self.method.locate(self.gmap, image)
        if estimate.located:
            if prior is not None and self._modelled:
                self._errors.append(max(abs(estimate.x_px - prior[0]), abs(estimate.y_px - prior[1])))
            self._history.append((int(stamp_ns), estimate.x_px, estimate.y_px))
            self._last_score = estimate.score
        else:
            self._history.clear()
            self._errors.clear()
            self._last_score = None
        return Step(estimate, mode, tried, prior, time.perf_counter() - start,
                    windows[0][1] if windows else None)
