"""Globally consistent mosaicing over the pair graph (beyond the thesis, Section 5.2.1).

The thesis chains each frame to the one before, so seam errors add up along
a column and between columns. Here, as in ASHLAR's tile aligner, the mosaic
is built in named stages, the same for a grid and a free path (the
:class:`._layout.Layout` supplies what differs: frames, pairs, null, prior, canvas):

1. pairs — every pair of frames whose nominal footprints overlap well
   (:meth:`.layout.Layout.pairs`);
2. null + threshold — frames known NOT to overlap, registered at a real
   pair's nominal offset, give the score a false match reaches; the pair
   threshold sits at a chosen false-match rate (:mod:`._acceptance`);
3. register + accept — each overlapping pair registered with the method's
   own features and score around its nominal offset; it counts when its
   score passes, its peak is inside the search window and it lies near its
   nominal offset;
4. :func:`solve` — all placements at once by robust least squares, anchored
   weakly to the recorded poses (:mod:`._pose_graph`);
5. :func:`compose_layers` — gray and features feathered (weights falling to 0
   at frame borders, so seams carry no false texture), every frame at its
   sub-pixel placement;
6. report — every pair (nominal and measured offset, score, verdict,
   residual), the thresholds, the map's consistency and its scale against
   the recorded poses (:mod:`._report`); :func:`._pair_graph.save_pair_graph` draws it.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ...datasets._plan import SurveyPlan, grid_plan
from ...datasets._session import Session
from ._acceptance import RegisteredPairs, register_and_accept
from ._compose import MosaicResult
from ._compose_tiles import compose_map
from ._frame_stream import PreparedFrames
from ._free_path import FreePathLayout
from ._layout import FeatureFn, GridLayout, Layout
from ._options import MosaicRun
from ._pair_registration import register_pair
from ._pose_graph import SolveResult, solve_placements
from ._report import graph_report


def layout_of(survey: Session, features: FeatureFn, plan: SurveyPlan | None, options: MosaicRun) -> Layout:
    """The survey's layout: a grid (the given ``plan``, else the survey's), or a free path when it has none."""
    if plan is None and grid_plan(survey) is None:
        return FreePathLayout(survey, features, options)
    return GridLayout(survey, features, plan, options)


def solve(layout: Layout, registered: RegisteredPairs) -> SolveResult:
    """Every used frame's placement from the accepted pairs (weighted by their common area) and the prior."""
    index = {frame: k for k, frame in enumerate(layout.used)}
    area = float(np.prod(layout.frame_size))
    rows = [(index[p.a], index[p.b], m.dx, m.dy, max(m.overlap_px, 1) / area) for p, m in registered.accepted()]
    o = layout.options
    return solve_placements(len(layout.used), np.array(rows, float).reshape(-1, 5), prior=layout.prior(),
                            prior_weight=o.prior_weight, rotation=o.rotation, loss=o.loss)


def compose_layers(layout: Layout, on_canvas: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The feathered feature and gray mosaics of the used frames at their placements."""
    return compose_map(layout.used, layout.layers, on_canvas[layout.used], shape, frame_size=layout.compose_size,
                       tiling=layout.options.tiling)


def mosaic_pairs(layout: Layout, *, register: Callable = register_pair) -> MosaicResult:
    """Mosaic a survey's layout: register and accept its pairs, solve, compose, report.

    ``register`` has the signature of :func:`._pair_registration.register_pair`.
    """
    pairs = layout.pairs()
    registered = register_and_accept(pairs, layout.nulls(pairs), PreparedFrames(layout.prepare), layout.options,
                                     register=register, too_small=layout.too_small)
    solved = solve(layout, registered)
    placements, on_canvas, shape = layout.place(solved)
    feature_mosaic, gray_mosaic = compose_layers(layout, on_canvas, shape)
    report = graph_report(registered, solved, placements, layout.used, layout.centres, layout.survey,
                          tolerance_pct=layout.options.scale_tolerance_pct, rigid=layout.rigid)
    report.update({"strategy": "global", "score": layout.options.score, "border_px": layout.options.border_px,
                   **layout.describe(pairs)})
    return MosaicResult(placements=placements, features=feature_mosaic, gray=gray_mosaic, report=report)


def mosaic_global(survey: Session, features: FeatureFn, *, plan: SurveyPlan | None = None,
                  options: MosaicRun | None = None, register: Callable = register_pair) -> MosaicResult:
    """Mosaic a survey by registering every overlapping pair and solving all placements at once.

    Parameters
    ----------
    survey : Session
        Survey frames; needs ``mm_per_px``. A grid's recorded poses (when
        every frame has one) give the nominal offsets and the weak prior, else
        its plan; a free path (no grid: :func:`datasets._plan.grid_plan` is
        None and no ``plan`` given) needs a pose for every frame.
    features : callable
        ``features(gray) -> ndarray``: the method's feature image of a frame.
    plan : SurveyPlan, optional
        Survey grid; default the survey's own.
    options : MosaicRun, optional
        Searches, acceptance, solve and scale check (default ``MosaicRun()``).
    register : callable
        Pair registration with the signature of
        :func:`methods.mosaic._pair_registration.register_pair`.

    Returns
    -------
    MosaicResult
        Placements (NaN rows for unused frames; a free path's yaw is the
        recorded one plus the solved correction), feathered feature and gray
        mosaics, and the report described in the module docstring.
    """
    options = options or MosaicRun()
    return mosaic_pairs(layout_of(survey, features, plan, options), register=register)
