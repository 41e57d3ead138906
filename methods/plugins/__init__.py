"""The built-in methods: the feature-method base, the Schwartz family, phase correlation and ORB."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "MosaicMethod": "._feature_method",
    "SchwartzMethod": "._schwartz",
    "SchwartzConfig": "._schwartz",
    "PhaseCorr": "._phase_corr",
    "Orb": "._orb",
})
