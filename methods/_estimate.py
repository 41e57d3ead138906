"""The answer of a localization: where the centre of the given image lies in the map, and
whether the located rule trusts it."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

VERDICTS = ("located", "ambiguous", "not_found", "window_edge")
"""The located rule's verdicts: ``located`` (one place stands out), ``ambiguous`` (two or
more places stand out: the floor holds copies, they are the candidates), ``not_found``
(no place stands out from chance) and ``window_edge`` (the best place of a window search
lies on the window's edge, so the true place may be outside it)."""

_DEFAULT_REASON = {"located": "the method claims this place", "ambiguous": "more than one place matches",
                   "not_found": "the method claims no place", "window_edge": "best place at the window's edge"}


def margin_confidence(best: float, second: float) -> float:
    """``1 − second/best`` in [0, 1]: how far the best place stands out from the next distinct one
    (0 when another matches as well, 1 when nothing else matches at all)."""
    return float(min(max(1.0 - second / best, 0.0), 1.0))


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
        Whether this place stands out from chance on its own: a second candidate
        that does is a copy the method cannot tell from the answer.
    chance : float
        Probability that an unrelated place stands out as far as this one (1 when
        the method does not measure it).
    """

    x_px: float
    y_px: float
    yaw: float
    score: float
    located: bool
    chance: float = 1.0

    def to_dict(self) -> dict:
        return {"x_px": self.x_px, "y_px": self.y_px, "yaw": self.yaw, "score": self.score,
                "located": self.located, "chance": self.chance}


@dataclass(frozen=True)
class Estimate:
    """The best place of a search and the located rule's verdict on it.

    The best place is kept whatever the verdict, so a caller (and the benchmark)
    can tell a right place that was declined from a wrong one.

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
        True exactly when ``verdict == "located"``. Given alone (older callers)
        it sets the verdict to ``located`` or ``not_found``; with neither
        given the verdict is ``not_found`` (only a rule says located).
    candidates : tuple of Candidate
        Best distinct places, best first (the answer's place first): for an
        ``ambiguous`` verdict the places that stand out; otherwise up to the
        ``candidates=k`` the caller asked for. Empty when none were asked for.
    verdict : str
        One of `VERDICTS`.
    reason : str
        One line saying why the rule gave this verdict.
    chance : float
        In [0, 1]; probability that chance (an unrelated place) stands out as far
        as the best place does. Smaller is surer.
    """

    x_px: float
    y_px: float
    yaw: float = 0.0
    score: float = 0.0
    confidence: float = 0.0
    located: bool | None = None
    candidates: tuple[Candidate, ...] = ()
    verdict: str = ""
    reason: str = ""
    chance: float | None = None

    def __post_init__(self):
        verdict = self.verdict or ("located" if self.located else "not_found")
        if verdict not in VERDICTS:
            raise ValueError(f"Estimate.verdict is {verdict!r}; use one of {', '.join(VERDICTS)}")
        if self.located is not None and bool(self.located) != (verdict == "located"):
            raise ValueError(f"Estimate.located={self.located} contradicts verdict {verdict!r}")
        chance = self.chance if self.chance is not None else (0.0 if verdict == "located" else 1.0)
        object.__setattr__(self, "verdict", verdict)
        object.__setattr__(self, "located", verdict == "located")
        object.__setattr__(self, "reason", self.reason or _DEFAULT_REASON[verdict])
        object.__setattr__(self, "chance", float(chance))
        object.__setattr__(self, "candidates", tuple(self.candidates))
        for name in ("x_px", "y_px", "yaw", "score", "confidence", "chance"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"Estimate.{name} is {value}; methods must return finite values "
                                 "(use Estimate.not_located())")
        if not 0.0 <= self.chance <= 1.0:
            raise ValueError(f"Estimate.chance is {self.chance}; it is a probability in [0, 1]")

    def to_dict(self) -> dict:
        """Plain JSON values (the candidates as a list of objects)."""
        return {"x_px": self.x_px, "y_px": self.y_px, "yaw": self.yaw, "score": self.score,
                "confidence": self.confidence, "located": self.located, "verdict": self.verdict,
                "reason": self.reason, "chance": self.chance,
                "candidates": [c.to_dict() for c in self.candidates]}

    def decided(self, verdict: str, reason: str, chance: float,
                candidates: tuple[Candidate, ...] | None = None) -> "Estimate":
        """This best place with the located rule's ``verdict`` (and its candidates, if given)."""
        return replace(self, located=None, verdict=verdict, reason=reason, chance=chance,
                       candidates=self.candidates if candidates is None else tuple(candidates))

    def answer_as_candidates(self, candidates: int) -> "Estimate":
        """This estimate, listing its own place as the only candidate when ``candidates`` > 1
        (for a method that finds no other)."""
        if candidates <= 1 or self.candidates:
            return self
        return replace(self, located=None, candidates=(
            Candidate(self.x_px, self.y_px, self.yaw, self.score, self.located, self.chance),))

    @classmethod
    def not_located(cls, score: float = 0.0, reason: str = "") -> "Estimate":
        """An estimate that claims no place and has none to keep (no search could run)."""
        score = float(score) if math.isfinite(score) else 0.0
        return cls(0.0, 0.0, 0.0, score, 0.0, False, reason=reason)
