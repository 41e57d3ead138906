"""The results site of ``groundmap report``: static pages made from run folders."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "build_site": "._site",
})
