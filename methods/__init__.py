"""Localization methods behind one interface: build a map once, locate many images.

>>> from groundmap import methods
>>> m = methods.get("i20_ratio")
>>> gmap = m.build_map(survey)          # doctest: +SKIP
>>> est = m.locate(gmap, image)         # doctest: +SKIP
"""

from .base import Method
from .estimate import Estimate
from .map import GroundMap
from .registry import DEFAULT_METHOD, available, get, register

# Built-in methods register themselves on import (filled in as they land).
from .plugins import builtin  # noqa: E402,F401

__all__ = ["DEFAULT_METHOD", "Estimate", "GroundMap", "Method", "available", "get", "register"]
