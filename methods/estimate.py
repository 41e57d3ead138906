"""The answer of a localization: where the centre of the given image lies in the map."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace


@dataclass(frozen=True)
class Candidate:
    """One of the best distinct places of a search (``Estimate.candidates``).

    Attributes
    ----------
    x_px, y_px : float
        Map-pixel position of the image centre there.
    yaw : float
        Yaw there, radians.
    score : float
        The method's score there.
    located : bool
        Whether the score passes the method's located decision: a second
        candidate that does is a copy the method cannot tell from the answer.
    """

    x_px: float
    y_px: float
    yaw: float
    score: float
    located: bool

    def to_dict(self) -> dict:
        return {"x_px": self.x_px, "y_px": self.y_px, "yaw": self.yaw, "score": self.score, "located": self.located}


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
    candidates : tuple of Candidate
        When ``locate`` was asked for ``candidates=k`` > 1: up to k best
        distinct places, best first (the answer's place first), so a caller
        sees a floor's copies instead of one guess. Empty otherwise.
    """

    x_px: float
    y_px: float
    yaw: float = 0.0
    score: float = 0.0
    confidence: float = 0.0
    located: bool = True
    candidates: tuple[Candidate, ...] = ()

    def __post_init__(self):
        for name in ("x_px", "y_px", "yaw", "score", "confidence"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Estimate.{name} is {value}; methods must return finite values "
                                 "(use Estimate.not_located())")

    def to_dict(self) -> dict:
        """Plain JSON values (the candidates as a list of objects)."""
        return {"x_px": self.x_px, "y_px": self.y_px, "yaw": self.yaw, "score": self.score,
                "confidence": self.confidence, "located": self.located,
                "candidates": [c.to_dict() for c in self.candidates]}

    def answer_as_candidates(self, candidates: int) -> "Estimate":
        """This estimate, listing its own place as the only candidate when ``candidates`` > 1
        (for a method that finds no other)."""
        if candidates <= 1 or self.candidates:
            return self
        return replace(self, candidates=(Candidate(self.x_px, self.y_px, self.yaw, self.score, self.located),))

    @classmethod
    def not_located(cls, score: float = 0.0) -> "Estimate":
        """An estimate that claims no place."""
        score = float(score) if math.isfinite(score) else 0.0
        return cls(0.0, 0.0, 0.0, score, 0.0, False)
