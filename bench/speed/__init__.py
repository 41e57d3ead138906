"""``groundmap speed``: how fast each method builds, locates and tracks on this machine, against its targets."""

from ..._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {"measure_speed": "._measure"})
