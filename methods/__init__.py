"""Localization methods behind one interface: build a map once, locate many images.

>>> from groundmap import methods
>>> m = methods.get("i20_ratio")
>>> gmap = m.build_map(survey)          # doctest: +SKIP
>>> est = m.locate(gmap, image)         # doctest: +SKIP

A new map type is a ``Config`` and ``features(gray)`` on :class:`SchwartzMethod`
(docs/adding-a-method.md); :class:`MosaicMethod` when it locates its own way.
"""

from ._base import Method
from ._config import locate_field
from ._estimate import Estimate
from ._map import GroundMap
from ._presets import PRESETS, Preset
from ._registry import DEFAULT_METHOD, available, describe, get, names, register

# Built-in methods register themselves on import.
from .plugins import _builtin as builtin  # noqa: E402,F401
from .plugins._feature_method import MosaicConfig, MosaicMethod  # noqa: E402
from .plugins._schwartz import SchwartzConfig, SchwartzMethod  # noqa: E402

__all__ = ["DEFAULT_METHOD", "PRESETS", "Estimate", "GroundMap", "Method", "MosaicConfig", "MosaicMethod", "Preset",
           "SchwartzConfig", "SchwartzMethod", "available", "describe", "get", "locate_field", "names", "register"]
