"""Locating one picture: the locate pipeline and its parts (the robust refinement, the search at any
heading, the located rules and their calibration)."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "LocatePipeline": "._pipeline",
    "Query": "._pipeline",
    "Match": "._pipeline",
    "Rule": "._rules",
    "Locator": "._robust",
    "RobustRefine": "._robust",
    "locate_any_heading": "._any_heading",
    "Decision": "._rules",
    "NullRule": "._rules",
    "ThresholdRule": "._rules",
    "BestPeakRule": "._rules",
    "InlierRule": "._rules",
    "calibrate": "._calibration",
})
