"""A map's chance model: what chance scores on this map, and how a true match scores, learned at build time.

The located rule (:mod:`methods.locate.rules`) asks two questions of every
search, and this model answers both without searching anything more:

* *Does the best stand out from chance?* :meth:`ChanceModel.chance` gives the
  probability that a search of ``n`` placements of a query of this size
  finds a chance place scoring as high. The model holds, for each learned
  query size, the per-placement tail of chance peaks (peaks of map patches
  searched against the map away from their own place,
  :mod:`methods.locate.chance_learn`), with scores measured in units of the
  query's own chance scale (:func:`methods.core.evidence.chance_scale`,
  from its power spectrum against the map patches' mean one):
  ``t = z/b``, ``z = −log(1 − s²)``. Patch ``k``'s peaks above its level
  ``u_k`` are exponential of scale ``β_k`` (read from ``d_k`` spacings),
  ``λ_k(t) = (c/m_k)·(1 + (t − u_k)/β_k/d_k)^−d_k`` per placement (``c``
  peaks above the level in its ``m_k`` placements; the exponential
  integrated over the uncertainty of ``β_k``); the floor's rate is their
  mean ``λ(t)`` (a mixture: the patches that repeat in part, or are smooth,
  weigh in with their heavier tails), and the best of ``n`` placements
  reaches ``t`` with probability ``1 − exp(−n·λ(t))``: one model for a
  whole map, a tile, a ``--near`` window and a tracking window.
* *Is a second place a copy?* :meth:`ChanceModel.copy_margin` is how far a
  true match's ``z`` spreads between two views of the same floor (the
  survey's own overlapping frames), at each pyramid level: a rival within it
  of the best explains the query as well as a true match is expected to.

The model is part of the map: :meth:`ChanceModel.to_extras` stores it in the
map file's extras, :meth:`ChanceModel.from_extras` reads it back, and
:meth:`ChanceModel.describe` says what it holds (``groundmap map info``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundmap.datasets.errors import UserError
from groundmap.methods.core.evidence import chance_scale, chance_z

#: Extras a map keeps for its chance model.
EXTRAS = ("chance_sizes", "chance_tails", "true_z", "chance_power")
#: Columns of ``tails``, one row per map patch: level ``u``, scale ``β``, spacings ``d``, placements
#: ``m`` searched, and whether the patch has an exact copy (a peak scoring like a true match).
TAIL_COLUMNS = ("level", "scale", "spacings", "placements", "copy")
#: Chance peaks above a patch's level (its level is the this-th best peak).
PEAKS_ABOVE = 4
#: Fewest patches with a tail for a size to be learned.
MIN_PATCHES = 8
#: Quantiles of a true match's ``z`` whose difference is the copy margin.
TRUE_SPREAD = (0.05, 0.95)


@dataclass(frozen=True)
class ChanceModel:
    """Chance and true-match statistics of one map, per learned query size.

    Attributes
    ----------
    sizes : ndarray, (S, 2)
        Learned query sizes ``(h, w)``, by increasing area.
    tails : ndarray, (S, K, 5)
        The chance tail of each map patch of each size (:data:`TAIL_COLUMNS`;
        NaN rows: patches without room for peaks).
    true_z_all : ndarray, (S, P, L)
        ``z`` of true matches (survey frame pairs) at pyramid levels ``0 … L−1``
        (NaN where a pair gave none).
    power : ndarray, (G, G)
        The mean power spectrum of map patches on the common frequency grid
        (:func:`methods.core.evidence.power_grid`): what a query's chance scale
        is read against (:func:`methods.core.evidence.chance_scale`).
    """

    sizes: np.ndarray
    tails: np.ndarray
    true_z_all: np.ndarray
    power: np.ndarray

    def __post_init__(self):
        learned = np.isfinite(self.tails[:, :, 0]).sum(axis=1) >= MIN_PATCHES
        if not learned.any():
            raise ValueError("no query size has a chance tail")
        object.__setattr__(self, "_learned", np.flatnonzero(learned))

    def _bracket(self, shape) -> list[tuple[int, float]]:
        """The learned sizes whose areas bracket ``shape``'s, with their weights (log-area interpolation;
        the nearest size outside the learned range)."""
        areas = np.log(self.sizes[self._learned, 0] * self.sizes[self._learned, 1].astype(float))
        a = math.log(max(float(shape[0]) * float(shape[1]), 1.0))
        if a <= areas[0] or len(areas) == 1:
            return [(int(self._learned[0]), 1.0)]
        if a >= areas[-1]:
            return [(int(self._learned[-1]), 1.0)]
        hi = int(np.searchsorted(areas, a))
        f = (a - areas[hi - 1]) / (areas[hi] - areas[hi - 1])
        return [(int(self._learned[hi - 1]), 1.0 - f), (int(self._learned[hi]), f)]

    def scale(self, power, shape) -> float:
        """The chance scale of a template of ``shape`` with power grid ``power`` on this map (0: no power)."""
        return 0.0 if power is None else chance_scale(power, self.power, int(shape[0]) * int(shape[1]))

    def chance(self, shape, score: float, power, placements: int) -> float:
        """Probability that chance gives a best as high as ``score`` in a search of ``placements``
        placements of a query of ``shape`` with power grid ``power``."""
        scale = self.scale(power, shape)
        if scale <= 0.0:
            return 1.0
        t = float(chance_z([score])[0]) / scale
        logs = []
        for index, weight in self._bracket(shape):
            rows = self.tails[index]
            level, beta, d, m = rows[np.isfinite(rows[:, 0]), :4].T
            per_place = float(np.mean(PEAKS_ABOVE / m * (1.0 + np.maximum(t - level, 0.0) / beta / d) ** (-d)))
            p = -math.expm1(-placements * per_place)
            logs.append((weight, math.log(max(p, 1e-300))))
        return float(min(1.0, math.exp(sum(w * v for w, v in logs))))

    def true_z(self, shape, level: int = 0) -> np.ndarray:
        """``z`` of the survey's true matches at pyramid ``level`` for a query of ``shape``: those of the
        learned size nearest in area that has at least four (a small map's frame pairs overlap too
        little for a large size; a true match's ``z`` depends little on the size)."""
        level = min(max(int(level), 0), self.true_z_all.shape[2] - 1)
        area = math.log(max(float(shape[0]) * float(shape[1]), 1.0))
        order = np.argsort(np.abs(np.log(self.sizes[:, 0] * self.sizes[:, 1].astype(float)) - area), kind="stable")
        for index in order:
            z = self.true_z_all[index, :, level]
            z = z[np.isfinite(z)]
            if len(z) >= 4:
                return z
        return np.zeros(0)

    def copy_margin(self, shape, level: int = 0) -> float:
        """How far (in ``z``) a true match's score spreads at pyramid ``level`` for a query of
        ``shape``: the difference of the :data:`TRUE_SPREAD` quantiles over the survey's pairs
        (0 when the survey has no pairs: only a place scoring as the best is a copy)."""
        z = self.true_z(shape, level)
        if len(z) < 4:
            return 0.0
        lo, hi = np.quantile(z, TRUE_SPREAD)
        return float(hi - lo)

    def to_extras(self) -> dict:
        """The arrays a map file keeps (:data:`EXTRAS`)."""
        return {"chance_sizes": np.asarray(self.sizes, np.int64), "chance_tails": np.asarray(self.tails, np.float64),
                "true_z": np.asarray(self.true_z_all, np.float64), "chance_power": np.asarray(self.power, np.float64)}

    @classmethod
    def from_extras(cls, extras: dict) -> "ChanceModel | None":
        """The model a map's extras hold, or None when they hold none (a map built without one)."""
        if not all(k in extras for k in EXTRAS):
            return None
        if np.ndim(extras["chance_tails"]) != 3 or np.shape(extras["chance_tails"])[2] != len(TAIL_COLUMNS):
            raise UserError("the map's chance model is of an older form; rebuild the map with `groundmap map build`")
        return cls(np.asarray(extras["chance_sizes"]), np.asarray(extras["chance_tails"]),
                   np.asarray(extras["true_z"]), np.asarray(extras["chance_power"]))

    def describe(self) -> list[str]:
        """One line per learned size: what the model holds (``groundmap map info``)."""
        lines = []
        for index, ((h, w), rows) in enumerate(zip(self.sizes, self.tails)):
            rows = rows[np.isfinite(rows[:, 0])]
            if index not in self._learned:
                lines.append(f"{h}x{w}: not learned (the map has too little room away from a patch)")
                continue
            (level, scale, _, placements), copies = np.median(rows[:, :4], axis=0), float(np.mean(rows[:, 4]))
            true = self.true_z((h, w))
            median = f"median true score {math.sqrt(-math.expm1(-float(np.median(true)))):.3f}" if len(true) else \
                "no survey pair"
            lines.append(f"{h}x{w}: chance tails of {len(rows)} map patches (median level {level:.1f}, scale "
                         f"{scale:.2f} in chance units, over {int(placements)} placements each); {copies:.0%} of "
                         f"patches have an exact copy; {len(true)} true matches (survey pairs), {median}, "
                         f"copy margin {self.copy_margin((h, w)):.2f} in z")
        return lines
