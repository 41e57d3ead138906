"""One hypothesis of where the camera is: a pose on the map with a covariance, moved and corrected.

A small Kalman filter per hypothesis: the state is ``(x_px, y_px, yaw)`` in
the map (yaw of the image axes relative to the map axes), the prediction
moves it by the camera's motion (:mod:`._motion`), the correction takes a
windowed map match as a direct measurement of all three.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ._motion import Motion, MotionNoise

#: A map match places the picture to a fraction of a pixel (sub-pixel peak) and its yaw to a
#: fraction of a degree; these are the measurement's standard deviations.
MATCH_SIGMA_PX = 0.5
MATCH_SIGMA_YAW = math.radians(0.5)
#: The published covariance is scaled by the consistency of the last this many matches' innovations...
CONSISTENCY_MATCHES = 90
#: ... once at least this many were seen, ...
MIN_CONSISTENCY_MATCHES = 10
#: ... within these bounds.
CONSISTENCY_RANGE = (0.05, 20.0)
#: Median of a χ² variable with 2 degrees of freedom (2·ln 2).
CHI2_2_MEDIAN = 2.0 * math.log(2.0)
#: The matches of a hypothesis are held against its odometry over this many frames (1 s at 30 Hz:
#: long enough for a place that only resembles the true one to drift off it, short enough that the
#: odometer's own bias, 1 % of 0.3 m, stays within its noise)...
ODOMETRY_FRAMES = 30
#: ... and refute it when their corrections there exceed the odometry's noise this far: the position's
#: (χ² with 2 degrees of freedom, 99.9 %) or the heading's (1 degree of freedom, 99.9 %).
REFUTE_CHI2 = 13.8
REFUTE_CHI2_YAW = 10.8
#: A turn the motion did not measure (carried on from earlier frames) is this uncertain, rad²: no
#: heading correction is held against it.
UNMEASURED_TURN_VAR = 1e6


@dataclass
class Hypothesis:
    """A place the camera may be: pose, covariance and how well the map has borne it out.

    Attributes
    ----------
    x, y : float
        Map pixels of the image centre.
    yaw : float
        Image axes relative to the map axes, radians.
    cov : ndarray (3, 3)
        Covariance of ``(x, y, yaw)`` (px², px·rad, rad²).
    support : int
        Frames in a row whose map match confirmed it.
    misses : int
        Frames in a row it was not confirmed.
    score : float
        Score of its last confirming match.
    best_score : float
        The best score of its matches: the bar a new match is held to
        (against the last one, a copy drifting out of step could lower
        the bar frame by frame).
    born : int
        Frame index at which it was made (a global candidate).
    anchored : bool
        It was born of a global answer the located rule called ``located``
        (a uniqueness test over the whole map), or is the last of the places
        an ``ambiguous`` answer gave, and it has been followed since.
    family : int
        Frame of the ambiguous answer it was born of (its siblings share it);
        -1 when born located.
    last_confirmed : int
        Frame of its last confirming match.
    coasted : int
        Frames in a row it was carried off the map.
    innovations : deque of float
        Normalized squared position innovations of its last matches.
    consistency : float
        How those innovations compare with what the filter predicts for them: their median over
        its expected value (χ² with 2 degrees of freedom); 1 until :data:`MIN_CONSISTENCY_MATCHES`
        matches have been seen. Updated by :meth:`correct` (not each frame it is published).
    corrections : deque of (dx, dy, var, dyaw, var_yaw)
        The last :data:`ODOMETRY_FRAMES` frames: the position (px) and heading (rad) each frame's
        match moved it by, and the variances (px² per axis, rad²) the odometry's noise added (see
        :attr:`disagreement`).
    """

    x: float
    y: float
    yaw: float
    cov: np.ndarray = field(default_factory=lambda: np.diag([MATCH_SIGMA_PX ** 2] * 2 + [MATCH_SIGMA_YAW ** 2]))
    support: int = 0
    misses: int = 0
    score: float = 0.0
    best_score: float = 0.0
    born: int = 0
    anchored: bool = False
    family: int = -1
    last_confirmed: int = -1
    coasted: int = 0
    innovations: deque = field(default_factory=lambda: deque(maxlen=CONSISTENCY_MATCHES))
    consistency: float = 1.0
    corrections: deque = field(default_factory=lambda: deque(maxlen=ODOMETRY_FRAMES))

    def published_covariance(self) -> np.ndarray:
        """The covariance to publish: the filter's, its position scaled by :attr:`consistency`.

        The filter's own noises are set cautious (its windows must never be too small); what the
        matches then do tells how far off they are. The windows keep the cautious covariance.
        """
        k = math.sqrt(self.consistency)
        scale = np.array([k, k, 1.0])
        return self.cov * np.outer(scale, scale)

    def born_at(self, sigma_px: float) -> "Hypothesis":
        """Give a new hypothesis its position's uncertainty (``sigma_px`` per axis): the start of what
        its matches are held to against the odometry."""
        self.cov = np.diag([sigma_px ** 2] * 2 + [MATCH_SIGMA_YAW ** 2])
        self.corrections.append((0.0, 0.0, sigma_px ** 2, 0.0, MATCH_SIGMA_YAW ** 2))
        return self

    @property
    def disagreement(self) -> float:
        """How far the matches of the last :data:`ODOMETRY_FRAMES` frames moved the hypothesis off its
        odometry, in the odometry's noise: ``|Σ correction|² / (Σ variance + 2 σ_match²)``, χ² with 2
        degrees of freedom when the matches and the odometry agree.

        The true place's matches correct only the odometry's error; a place that merely resembles it
        (a partial copy, a peak of chance on a floor the map does not hold) has matches that wander
        about the prediction, and their sum grows faster than the odometry's noise.
        """
        dx, dy, var = (sum(c[i] for c in self.corrections) for i in range(3))
        return (dx * dx + dy * dy) / (var + 2.0 * MATCH_SIGMA_PX ** 2)

    @property
    def yaw_disagreement(self) -> float:
        """:attr:`disagreement` of the heading: ``(Σ turn correction)² / (Σ variance + 2 σ_yaw²)``, χ² with
        1 degree of freedom when they agree (a look-alike the windows must keep turning, as the robot
        drives straight, does not)."""
        dyaw, var = (sum(c[i] for c in self.corrections) for i in (3, 4))
        return dyaw * dyaw / (var + 2.0 * MATCH_SIGMA_YAW ** 2)

    @property
    def refuted(self) -> bool:
        """Its matches disagree with the odometry: :attr:`disagreement` above :data:`REFUTE_CHI2` or
        :attr:`yaw_disagreement` above :data:`REFUTE_CHI2_YAW`."""
        return self.disagreement > REFUTE_CHI2 or self.yaw_disagreement > REFUTE_CHI2_YAW

    @property
    def sigma_px(self) -> float:
        """Standard deviation of the position along its worst axis, px."""
        return float(math.sqrt(max(np.linalg.eigvalsh(self.cov[:2, :2]).max(), 0.0)))

    def predict(self, motion: Motion, noise: MotionNoise, px_per_m: float) -> None:
        """Move by ``motion`` (camera axes) and grow the covariance by its noise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        du, dv = motion.du_m * px_per_m, motion.dv_m * px_per_m
        self.x += c * du - s * dv
        self.y += s * du + c * dv
        self.yaw += motion.dyaw
        jac = np.array([[1.0, 0.0, -s * du - c * dv], [0.0, 1.0, c * du - s * dv], [0.0, 0.0, 1.0]])
        var_t, var_r = noise.variances(motion)
        grown = jac @ self.cov @ jac.T + np.diag([var_t * px_per_m ** 2] * 2 + [var_r])
        turn_var = float(grown[2, 2] - self.cov[2, 2]) if motion.measured_yaw else UNMEASURED_TURN_VAR
        self.corrections.append((0.0, 0.0, 0.5 * float(grown[0, 0] + grown[1, 1] - self.cov[0, 0] - self.cov[1, 1]),
                                 0.0, turn_var))
        self.cov = grown

    def correct(self, x: float, y: float, yaw: float, score: float, frame: int) -> None:
        """Fuse a map match at ``(x, y, yaw)`` (Kalman update, measurement of the whole state); the
        position's normalized innovation goes to :attr:`innovations`."""
        meas = np.diag([MATCH_SIGMA_PX ** 2] * 2 + [MATCH_SIGMA_YAW ** 2])
        spread = self.cov + meas
        gain = self.cov @ np.linalg.inv(spread)
        innovation = np.array([x - self.x, y - self.y, math.remainder(yaw - self.yaw, math.tau)])
        self.innovations.append(float(innovation[:2] @ np.linalg.solve(spread[:2, :2], innovation[:2])))
        if len(self.innovations) >= MIN_CONSISTENCY_MATCHES:
            ratio = statistics.median(self.innovations) / CHI2_2_MEDIAN   # 90 floats: no array needed
            self.consistency = min(max(ratio, CONSISTENCY_RANGE[0]), CONSISTENCY_RANGE[1])
        step = gain @ innovation
        if self.corrections:   # this frame's entry (its prediction's noise) gains the match's move
            cx, cy, var, cyaw, var_yaw = self.corrections[-1]
            self.corrections[-1] = (cx + float(step[0]), cy + float(step[1]), var, cyaw + float(step[2]), var_yaw)
        self.x, self.y, self.yaw = np.array([self.x, self.y, self.yaw]) + step
        self.cov = (np.eye(3) - gain) @ self.cov
        self.cov = 0.5 * (self.cov + self.cov.T)
        self.support += 1
        self.misses = self.coasted = 0
        self.score = float(score)
        self.best_score = max(self.best_score, self.score)
        self.last_confirmed = int(frame)

    def miss(self) -> None:
        self.support = 0
        self.misses += 1

    def coast(self) -> None:
        """Its view lies off the map: carried by the motion alone, neither confirmed nor refuted."""
        self.support = 0
        self.coasted += 1

    def distance_px(self, other: "Hypothesis") -> float:
        return math.hypot(self.x - other.x, self.y - other.y)
