"""Following a robot over a map: the hypothesis tracker with odometry, the window tracker, their MCAP output."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "HypothesisTracker": "._bank",
    "Tracker": "._tracker",
    "TrackWriter": "._writer",
    "run_track": "._run",
    "TrackSummary": "._run",
})
