"""Mosaicing a survey into a ground map: the sequential mosaic and one pair-graph pipeline over a grid or free-path layout."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "MosaicResult": "._compose",
    "MosaicRun": "._options",
    "mosaic_global": "._pipeline",
    "mosaic_sequential": "._sequential",
    "save_preview": "._preview",
})
