"""Locating one picture: the robust locator, the search at any heading, the located decisions and their calibration."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "Locator": "._robust",
    "locate_any_heading": "._any_heading",
    "Decision": "._rules",
    "NullRule": "._rules",
    "ThresholdRule": "._rules",
    "BestPeakRule": "._rules",
    "InlierRule": "._rules",
    "calibrate": "._calibration",
})
