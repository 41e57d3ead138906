"""The numeric core: features, FFT scores and peaks, the map searcher, thread caps."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "MapSearcher": "._search",
    "Searcher": "._protocol",
    "SurfaceSearcher": "._protocol",
    "InlierSearcher": "._protocol",
    "window_edge": "._window",
    "Evidence": "._evidence",
    "to_gray": "._features",
    "normalize_gray": "._features",
    "log_enhance": "._features",
    "i20_angle": "._features",
    "i20_ratio": "._features",
    "schwartz_scores": "._scores",
})
