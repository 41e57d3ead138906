"""The settings of one mosaic run, in one place: searches, pair acceptance, the placement solve, the scale
check, and where its pairs are registered and how its canvas is tiled. A method fills them from its
build-time config group (:class:`methods._options.MosaicOptions`) and the build's tiling and scheduler."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import UserError
from .._tiles import Tiling
from ._pair_registration import SCORES
from ._pose_graph import LOSSES


@dataclass(frozen=True)
class MosaicRun:
    """How one survey is mosaiced, one run's settings (sequential or over the pair graph, a grid or a free path).

    Attributes
    ----------
    score : {"schwartz", "phase"}
        How a pair's offsets are scored (:func:`._pair_registration.register_pair`).
    every_other : bool
        Use stops 0, 2, 4, … of a grid only (the thesis's "9 boundaries").
    stop_search_px : int
        Search half-width for pairs in one grid column; on a free path, for
        two frames next to each other on the path (before the odometry's drift).
    column_search_px : int
        Search half-width for grid pairs across columns.
    min_overlap : float
        Smallest common area a pair match may use, as a fraction of the nominal one.
    min_pair_overlap : float
        Besides successive frames, frames whose nominal footprints share at
        least this fraction of a frame are registered (narrower seams match poorly).
    false_match_rate : float
        Fraction of non-overlapping pairs allowed to pass the pair threshold.
    null_samples : int
        Number of non-overlapping registrations that set the threshold.
    max_deviation : float
        A pair is rejected when its offset lies farther than this fraction of
        its search half-width from the nominal offset.
    border_px : int
        Band at each frame border left out of pair matching (filters reach past it).
    rotation : bool
        Also solve a small yaw per frame from the pair offsets.
    loss : {"huber", "cauchy"}
        Robust loss of the placement solve.
    prior_weight : float
        Weight of the recorded poses relative to one pair.
    seed : int
        Seed of the null-pair draw.
    odometry_drift_pct : float
        Free path: how far (percent of the path driven between two frames)
        their recorded poses may disagree; twice the 1 % a wheeled robot's
        odometry drifts, so the search holds the true offset.
    max_search_px : int
        Free path: the largest search half-width (pairs far apart along the path).
    scale_tolerance_pct : float
        The mosaic warns when its placements and the recorded poses differ in
        scale by more than this (twice the odometry's allowed drift: a
        robot's distances are that good, a wrong ``mm_per_px`` is not).
    tiling : Tiling
        The canvas's tiles and the size above which it is composed into a
        file (the same mosaic either way); the map keeps the tile side.
    scheduler : str or None
        Address of a Dask scheduler to register the pairs on (``tcp://HOST:PORT``),
        or None for this process's threads (the same answers either way).
    """

    score: str = "schwartz"
    every_other: bool = False
    stop_search_px: int = 16
    column_search_px: int = 24
    min_overlap: float = 0.5
    min_pair_overlap: float = 0.1
    false_match_rate: float = 0.01
    null_samples: int = 200
    max_deviation: float = 0.75
    border_px: int = 4
    rotation: bool = True
    loss: str = "huber"
    prior_weight: float = 1e-3
    seed: int = 0
    odometry_drift_pct: float = 2.0
    max_search_px: int = 96
    scale_tolerance_pct: float = 4.0
    tiling: Tiling = Tiling()
    scheduler: str | None = None

    def __post_init__(self):
        if self.score not in SCORES:
            raise UserError(f"score={self.score!r}: choose one of {', '.join(SCORES)}")
        if self.loss not in LOSSES:
            raise UserError(f"loss={self.loss!r}: choose one of {', '.join(LOSSES)}")
        for name in ("min_overlap", "min_pair_overlap", "false_match_rate"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise UserError(f"{name}={getattr(self, name)!r}: need a fraction in [0, 1]")
        for name in ("odometry_drift_pct", "scale_tolerance_pct", "prior_weight", "max_deviation"):
            if not getattr(self, name) > 0:
                raise UserError(f"{name}={getattr(self, name)!r}: need a number > 0")
