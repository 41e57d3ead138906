"""Fast Schwartz-score search of one map for many templates.

:class:`MapSearcher` keeps what every query reuses — the map and its
reductions, their spectra at fast FFT sizes, the integral images of their
energy, the window norms per template shape — and answers three kinds of
question:

* ``scores(t)``: the same surface as :func:`methods.core._scores.schwartz_scores`;
* ``locate(t)``: global search, coarse-to-fine by default. The template and
  the map are reduced (``cv2.pyrDown``, real and imaginary parts as two
  channels); the best peaks of a *candidate level* one halving below
  ``levels`` are verified at ``levels`` until no other peak could win, and
  the best seeds are refined at full resolution, by climbing on single
  scores (smooth features) or in batched FFT boxes. When the candidate level
  cannot decide, the search starts at ``levels``;
* ``locate(t, window=...)``: only the placements in a window, computed on the
  sub-image alone (tracking).

The thesis shrank its ~2000×2000 map to make the search bearable
(Section 4.4); coarse-to-fine keeps full resolution for the answer, which on
the benchmark is the exhaustive search's (docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import UserError
from .._config import whole_number
from ._evidence import RIVALS, Evidence, null_surface, surface_evidence
from ._features import as_feature
from ._levels import Level, Query
from ._peaks import Peak
from ._pyramid import MIN_COARSE_SIDE, auto_levels, phase_robustness, reduce, shift_robustness
from ._refine import block_peak, climb_seeds, climb_template, refine_boxes
from ._scores import check_template
from ._seeds import level_seeds, ranks_its_crops, verified_seeds
from ._stopwatch import deciding

__all__ = ["MapSearcher"]


#: The full-resolution answer climbs from its seed by single scalar products (no FFT box) when a
#: shift as large as a seed's error (half a coarse pixel) keeps at least this share of a match's
#: score contrast (:func:`shift_robustness`).
MIN_SHIFT_ROBUSTNESS = 0.9

#: The most halvings of the map: ``levels`` ≤ 4, so a candidate level exists for ``levels`` ≤ 3.
MAX_LEVELS = 4

#: Windows with at most this many placements (radius ≤ 64 px) are searched exhaustively: one FFT
#: of the sub-image is then cheaper than the coarse level plus the refinement of its candidates.
EXHAUSTIVE_PLACEMENTS = 129 * 129


class MapSearcher:
    """Schwartz-score search of one map feature image, precomputed for many queries.

    Parameters
    ----------
    image : (H, W) ndarray
        Map feature image, float32 or complex64 (other real dtypes are converted).
    levels : int, optional
        How many times the coarse level halves the map (0–4; 0 disables the
        coarse-to-fine search). By default the searcher picks the most
        reduction up to 2 (4× smaller) that the features survive
        (:func:`auto_levels`): 2 for smooth features such as I20 or
        normalized gray, 0 for sharp ones such as LoG-enhanced gray, whose
        coarse image depends on the sampling phase and would mislead the
        search. The chosen value is the ``levels`` attribute.

    Notes
    -----
    A global search of a template large enough (at least
    :data:`MIN_COARSE_SIDE` pixels a side once halved ``levels + 1`` times)
    starts one level coarser still: its best :data:`SEEDS_PER_CANDIDATE` ×
    ``candidates`` peaks are verified at ``levels`` in small boxes, and the
    verified answer is taken only if no other peak of that *candidate level*
    could beat it (:meth:`locate`); otherwise the search starts at ``levels``.

    Building costs the choice of ``levels`` (a few reduced crops), the FFTs
    of the two reduced maps, the self-tests that decide how the search runs
    on these features (phase robustness of both levels, whether the
    candidate level finds its own crops, whether a true peak is broad enough
    to climb: :func:`shift_robustness`) and the integral images of the
    energy; the full-resolution spectrum is computed on the first exhaustive
    search. Pickling keeps only the image and the options; the caches are
    rebuilt on unpickling (the bench ships maps to worker processes).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> texture = cv2.GaussianBlur(rng.standard_normal((400, 500)).astype(np.float32), (0, 0), 2)
    >>> searcher = MapSearcher(texture)
    >>> peak = searcher.locate(texture[100:160, 220:300])
    >>> peak.ix, peak.iy, round(peak.score, 4)
    (220, 100, 1.0)
    """

    def __init__(self, image, *, levels: int | None = None):
        if levels is not None:
            whole_number("levels", levels, 0, MAX_LEVELS)   # 0: no coarse level; None: chosen from the features
        self.image = as_feature(image, name="map")
        self._requested_levels = None if levels is None else int(levels)
        self._build()

    def _build(self) -> None:
        self._full = Level(self.image, eager=False)
        if self._full.integral[-1, -1] <= 0.0:
            raise UserError(f"map: the {self.image.shape[0]}×{self.image.shape[1]} feature image is zero "
                            "everywhere, so nothing can match; rebuild the map from a survey with texture")
        requested = self._requested_levels
        self.levels = auto_levels(self.image) if requested is None else requested
        self._coarse = (Level(reduce(self.image, self.levels), eager=True, factor=2 ** self.levels)
                        if self.levels else None)
        self._coarse_robustness = (phase_robustness(self.image, self.levels, coarse=self._coarse.image)
                                   if self.levels else 1.0)
        self._climbable = (self.levels > 0 and shift_robustness(self.image, max(1, 2 ** (self.levels - 1)))
                           >= MIN_SHIFT_ROBUSTNESS)
        self._seed_level, self._seed_robustness = None, 0.0
        if 1 <= self.levels < MAX_LEVELS:
            seeds = reduce(self._coarse.image, 1)
            robustness = phase_robustness(self.image, self.levels + 1, coarse=seeds)
            if robustness > 0.0:
                upper = Level(seeds, eager=True, factor=2 ** (self.levels + 1))
                if ranks_its_crops(self.image, upper, self.levels + 1):
                    self._seed_level, self._seed_robustness = upper, robustness

    def __getstate__(self) -> dict:
        return {"image": self.image, "levels": self._requested_levels}

    def __setstate__(self, state: dict) -> None:
        self.image, self._requested_levels = state["image"], state["levels"]
        self._build()

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the map."""
        return self.image.shape

    def _template(self, template) -> np.ndarray:
        t = as_feature(template, name="template")
        check_template(self.image, t)
        if t.dtype.kind == "c" and self.image.dtype.kind == "f":
            raise UserError("template: complex template but the map is real; compute both with the same "
                            "feature function")
        return t.astype(self.image.dtype, copy=False)

    def _window(self, window, size):
        """Inclusive ``(x0, y0, x1, y1)`` → the integer window and its half-open ranges clipped to the map.

        Returns ``(x0, y0, x1, y1)`` as integers (floor/ceil, so fractional
        bounds widen the window) and the clipped ``(rows, cols)`` ranges;
        ``window=None`` is every valid placement.
        """
        rows, cols = self._full.valid(size)
        if window is None:
            return (0, 0, cols - 1, rows - 1), ((0, rows), (0, cols))
        try:
            bounds = tuple(float(v) for v in window)
        except (TypeError, ValueError):
            bounds = ()
        if len(bounds) != 4:
            raise UserError(f"window={window!r}: need four numbers (x0, y0, x1, y1) of top-left "
                            "placements in map pixels")
        if not all(math.isfinite(v) for v in bounds) or bounds[2] < bounds[0] or bounds[3] < bounds[1]:
            raise UserError(f"window={window!r}: need finite x0 ≤ x1 and y0 ≤ y1 (map pixels)")
        x0, y0 = math.floor(bounds[0]), math.floor(bounds[1])
        x1, y1 = math.ceil(bounds[2]), math.ceil(bounds[3])
        return (x0, y0, x1, y1), ((max(y0, 0), min(y1 + 1, rows)), (max(x0, 0), min(x1 + 1, cols)))

    def scores(self, template, *, window=None) -> np.ndarray:
        """Schwartz scores of ``template`` at every placement, or in a window of placements.

        Parameters
        ----------
        template : (h, w) ndarray
            Template in the map's features (real for a real map).
        window : (x0, y0, x1, y1), optional
            Inclusive range of top-left placements (x = column, y = row);
            only that block is computed, from the sub-image it covers.

        Returns
        -------
        ndarray of float32
            Shape (H − h + 1, W − w + 1), or (y1 − y0 + 1, x1 − x0 + 1) for a
            window (placements outside the map score 0). Same values as
            :func:`methods.core._scores.schwartz_scores`.
        """
        t = self._template(template)
        (wx0, wy0, wx1, wy1), ((y0, y1), (x0, x1)) = self._window(window, t.shape)
        out = np.zeros((wy1 - wy0 + 1, wx1 - wx0 + 1), np.float32)
        if y1 > y0 and x1 > x0:
            out[y0 - wy0:y1 - wy0, x0 - wx0:x1 - wx0] = self._full.block_scores(Query(t), (y0, y1), (x0, x1))
        return out

    def locate(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
               exclusion_px: float | None = None, exclude=None) -> Peak:
        """Best full-resolution placement of ``template``, sub-pixel, with the next distinct peak.

        Parameters
        ----------
        template : (h, w) ndarray
            Template in the map's features.
        window : (x0, y0, x1, y1), optional
            Inclusive range of top-left placements to search (tracking),
            clipped to the map; default every placement.
        coarse : bool, optional
            Search coarse-to-fine (default) or exhaustively at full
            resolution. Windows with at most :data:`EXHAUSTIVE_PLACEMENTS`
            placements (a radius up to 64 px) are always searched exhaustively,
            which is faster there.
        candidates : int, optional
            How wide the coarse stages look: a coarse level passes on its
            best :data:`SEEDS_PER_CANDIDATE` × ``candidates`` distinct peaks,
            best first, and each is examined (verified or refined) only while
            its coarse score could still beat the best found so far; the
            candidate level hands its best ``candidates`` verified peaks on.
        exclusion_px : float, optional
            Radius (px, Chebyshev) that separates distinct peaks; default 8.
        exclude : (x0, y0, x1, y1) or list of them, optional
            Inclusive range(s) of top-left placements that may not be the
            answer (every level scores them 0): a null sample's true place, so
            that the search finds the best *false* place in one pass, or the
            candidates found so far, so that it finds the next.

        Returns
        -------
        Peak
            Top-left placement in map pixels; ``Peak.none()`` (score 0) for a
            zero-energy template or a window outside the map. Coarse-to-fine,
            ``second`` is the best other refined candidate, a local peak
            beside the best one or the runner-up's score at its place: a
            lower bound of the exhaustive ``second``.
        """
        return self._search(template, window=window, coarse=coarse, candidates=candidates,
                            exclusion_px=exclusion_px, exclude=exclude)[0]

    def locate_with_evidence(self, template, *, window=None, coarse: bool = True, candidates: int = 4,
                             rivals: int = RIVALS) -> tuple[Peak, Evidence]:
        """:meth:`locate`, with what the located rule (:mod:`methods.locate._rules`) decides on.

        The evidence is read from the surface the search ranks every place on:
        the map reduced ``levels`` times (the candidate level's shortcut is not
        taken: its coarser surface tells places apart less well), or the
        full-resolution block of an exhaustive search (a window); the same
        placements are scored once more with the query turned by 180°, the null
        (:func:`methods.core._evidence.null_surface`).

        Parameters
        ----------
        template, window, coarse, candidates
            As :meth:`locate`.
        rivals : int
            Most rivals (:func:`methods.core._peaks.distinct_rivals`).

        Returns
        -------
        peak : Peak
            As :meth:`locate`.
        evidence : Evidence
            Best, rivals, null peaks and whether the best lies on the window's edge.
        """
        peak, query = self._search(template, window=window, coarse=coarse, candidates=candidates, decide=True)
        (h, w), valid = query.shape, self._full.valid(query.shape)
        if peak.score <= 0.0 or query.surface is None:
            return peak, Evidence(0.0, (peak.x + (w - 1) / 2.0, peak.y + (h - 1) / 2.0))
        _, (rows, cols) = self._window(window, query.shape)
        factor = query.surface[1]
        with deciding():   # the null search and the evidence are the decision's cost, not the search's
            null = null_surface(query, self._full if factor == 1 else self._coarse, 0 if factor == 1 else self.levels)
            return peak, surface_evidence(query, peak, null, rows=rows, cols=cols, valid=valid, rivals=rivals,
                                          full=self._full)

    def _search(self, template, *, window, coarse: bool, candidates: int, exclusion_px: float | None = None,
                exclude=None, decide: bool = False) -> tuple[Peak, Query]:
        """:meth:`locate`'s search; with ``decide`` the query keeps its ranking surface."""
        t = self._template(template)
        exclusion = 8.0 if exclusion_px is None else float(exclusion_px)
        if not (math.isfinite(exclusion) and exclusion >= 0):
            raise UserError(f"exclusion_px={exclusion_px}; need a finite radius ≥ 0 px")
        whole_number("candidates", candidates, 1)
        _, (rows, cols) = self._window(window, t.shape)
        query = Query(t)
        query.keep_surface = decide
        if exclude is not None:
            boxes = [exclude] if np.ndim(exclude) == 1 else exclude
            query.banned = tuple((int(y0), int(y1) + 1, int(x0), int(x1) + 1) for x0, y0, x1, y1 in boxes)
        if rows[1] <= rows[0] or cols[1] <= cols[0] or query.energy <= 0.0:
            return Peak.none(), query
        factor = 2 ** self.levels
        exhaustive = (not coarse or self._coarse is None or min(t.shape) < MIN_COARSE_SIDE * factor
                      or (rows[1] - rows[0]) * (cols[1] - cols[0]) <= EXHAUSTIVE_PLACEMENTS)
        if exhaustive:
            return block_peak(self._full, query, rows, cols, exclusion), query
        return self._coarse_to_fine(query, rows, cols, int(candidates), exclusion), query

    def climb(self, template, place: Peak, *, window=None, stride: int = 1, steps: int = 4) -> Peak:
        """The full-resolution peak reached from ``place`` by climbing on single scalar products.

        For a template that changed a little from the one that found
        ``place`` (the query turned back by its yaw): from the placement,
        score it and its four neighbours, move to the best while that is a
        neighbour (at most ``steps`` moves, inside ``window``), and fit a
        parabola along each axis. Five scores instead of a windowed FFT
        search. Meant for smooth features, whose peak is broad (a sharp one
        may be missed from a pixel away).

        Parameters
        ----------
        template : (h, w) ndarray
            The template sampled every ``stride`` pixels: its pixel (i, j)
            is matched with map pixel (y + stride·i, x + stride·j).
        place : Peak
            Starting top-left placement.
        window : (x0, y0, x1, y1), optional
            Inclusive placements the answer must stay in; default all.
        stride : int
            Sampling step of the template (smooth features keep their peak
            at a step of a few pixels, for a fraction of the cost).
        steps : int
            Most moves.

        Returns
        -------
        Peak
            Sub-pixel placement and its Schwartz score over the sampled
            pixels; ``second`` is 0.
        """
        t = self._template(template)
        h, w = (t.shape[0] - 1) * stride + 1, (t.shape[1] - 1) * stride + 1   # the map area it spans
        _, (rows, cols) = self._window(window, (h, w))
        if rows[1] <= rows[0] or cols[1] <= cols[0]:
            return Peak.none()
        return climb_template(self.image, t, place, rows, cols, stride=stride, steps=steps)

    def _coarse_to_fine(self, query: Query, rows, cols, count: int, exclusion: float) -> Peak:
        # A null sample (its true place banned) starts at ``levels``: with the true place gone no
        # peak stands out on a floor that does not repeat, so the candidate level cannot decide.
        # A search that keeps its surface for the located test starts there too (see locate_with_evidence).
        shortcut = not query.banned and not query.keep_surface
        seeds = verified_seeds(self, query, rows, cols, count, exclusion) if shortcut else None
        if seeds is None:
            seeds = level_seeds(self, query, rows, cols, count, exclusion)
        if seeds is None:   # no placement of the coarse level lies in the window
            return block_peak(self._full, query, rows, cols, exclusion)
        return self._refine(query, *seeds, rows, cols, exclusion)

    def _refine(self, query: Query, seeds: np.ndarray, seed_scores: np.ndarray, rows, cols,
                exclusion: float) -> Peak:
        """Best full-resolution peak near the seeds (placements at ``levels``, best first).

        The best seed is refined first; the others only if their coarse score
        could still beat it (above ρ × its full-resolution score, ρ the phase
        robustness of ``levels``, as in :meth:`_verified_seeds`), in one batch.
        ``second`` is the best refined other peak, or else the score of the
        runner-up seed at its place (one scalar product): either is a lower
        bound of the exhaustive second.
        """
        def refine(chosen: np.ndarray, bar: float = 0.0) -> list[Peak]:
            if self._climbable:
                return climb_seeds(self._full, query, chosen, 2 ** self.levels, rows, cols)
            return refine_boxes(self._full, query, chosen, 2 ** self.levels, rows, cols, exclusion, bar)

        refined = refine(seeds[:1])
        bar = self._coarse_robustness * refined[0].score
        rest = [k for k in range(1, len(seeds)) if seed_scores[k] > bar]
        if rest:
            refined += refine(seeds[rest], bar)
        best = max(refined, key=lambda p: p.score)
        if best.score <= 0:
            return Peak.none()
        others = [p.score for p in refined if max(abs(p.ix - best.ix), abs(p.iy - best.iy)) > exclusion]
        if len(seeds) > 1 and not rest:
            others.append(self._runner_up(query, 2 ** self.levels * seeds[1], best, rows, cols, exclusion))
        return Peak(best.x, best.y, best.score, max([best.second, *others]), best.ix, best.iy)

    def _runner_up(self, query: Query, seed: np.ndarray, best: Peak, rows, cols, exclusion: float) -> float:
        """Score at the placement nearest a full-resolution seed (inside the window), if distinct from ``best``."""
        y = min(max(int(round(seed[0])), rows[0]), rows[1] - 1)
        x = min(max(int(round(seed[1])), cols[0]), cols[1] - 1)
        if max(abs(y - best.iy), abs(x - best.ix)) <= exclusion:
            return 0.0
        return float(self._full.point_scores(query, np.array([(y, x)]))[0])
