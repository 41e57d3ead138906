"""The answer of a localization: where the centre of the given image lies in the map."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Estimate:
    """Where the centre of a located image lies in map pixels.

    Attributes
    ----------
    x_px, y_px : float
        Map-pixel position of the **centre of the given image** (column, row;
        the centre of pixel (0, 0) is (0, 0)).
    yaw : float
        Rotation of the image axes relative to the map axes, radians.
    score : float
        The method's best match score (e.g. the Schwartz score in [0, 1]).
    confidence : float
        In [0, 1]; how much the best peak stands out from the next distinct one.
    located : bool
        False when the method does not claim a place (then the position is
        meaningless but still finite).
    """

    x_px: float
    y_px: float
    yaw: float = 0.0
    score: float = 0.0
    confidence: float = 0.0
    located: bool = True

    def __post_init__(self):
        for name in ("x_px", "y_px", "yaw", "score", "confidence"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Estimate.{name} is {value}; methods must return finite values "
                                 "(use Estimate.not_located())")

    @classmethod
    def not_located(cls, score: float = 0.0) -> "Estimate":
        """An estimate that claims no place."""
        score = float(score) if math.isfinite(score) else 0.0
        return cls(0.0, 0.0, 0.0, score, 0.0, False)
