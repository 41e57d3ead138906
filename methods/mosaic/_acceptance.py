"""Which registered survey pairs count: a threshold set from pairs known not to overlap, then three tests.

As in ASHLAR's tile aligner, the score a false match reaches is measured,
not guessed: frames that cannot overlap are registered at a real pair's
nominal offset, and the pair threshold sits where only ``false_match_rate``
of them would pass. A real pair then counts when its score passes, its peak
is inside the search window and it lies near its nominal offset.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ...errors import UserError
from ..locate._calibration import Calibration, calibrate
from ._frame_stream import PreparedFrames, register_streamed
from ._options import MosaicRun
from ._survey_pairs import Pair


def accept(pair: Pair, match, threshold: float, max_deviation: float) -> str:
    """Why a registered pair is rejected (``"score"``, ``"edge"``, ``"deviation"``), or ``""`` when accepted."""
    if not match.score > threshold:
        return "score"
    if match.at_edge:
        return "edge"
    if np.hypot(match.dx - pair.nominal[0], match.dy - pair.nominal[1]) > max_deviation * pair.search_px:
        return "deviation"
    return ""


@dataclass
class RegisteredPairs:
    """Every overlapping pair registered and judged.

    Attributes
    ----------
    pairs : list of Pair
    matches : list of PairMatch
        One per pair, in the same order.
    verdicts : list of str
        :func:`accept` of each pair (``""`` accepted).
    threshold : Calibration
        The pair threshold and the null it came from.
    """

    pairs: list
    matches: list
    verdicts: list
    threshold: Calibration

    def accepted(self) -> list[tuple[Pair, object]]:
        """``(pair, match)`` of the accepted pairs, in order."""
        return [(p, m) for p, m, v in zip(self.pairs, self.matches, self.verdicts) if not v]


def register_and_accept(pairs: list, nulls: list, frames: PreparedFrames, options: MosaicRun, *,
                        register: Callable, too_small: str) -> RegisteredPairs:
    """Register the null pairs, set the pair threshold from them, then register and judge ``pairs``.

    ``too_small`` opens the error when the null is too small to show the
    false-match rate (e.g. ``"global mosaic: survey too small"``).
    """
    kwargs = {"score": options.score, "min_overlap": options.min_overlap}
    null_matches = register_streamed(nulls, frames, register, kwargs, desc="null pairs", scheduler=options.scheduler)
    try:
        threshold = calibrate([m.score for m in null_matches], options.false_match_rate)
    except UserError as exc:
        raise UserError(too_small.format(reason=exc)) from exc
    matches = register_streamed(pairs, frames, register, kwargs, desc="pairs", scheduler=options.scheduler)
    verdicts = [accept(p, m, threshold.threshold, options.max_deviation) for p, m in zip(pairs, matches)]
    return RegisteredPairs(pairs, matches, verdicts, threshold)
