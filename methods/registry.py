"""The visible registry of methods (name → class), plus third-party entry points.

Built-in methods register themselves with :func:`register` when their module
is imported (``methods/__init__.py`` imports them all). Third-party packages
add classes through the ``groundmap.methods`` entry-point group, loaded on
first use.
"""

from __future__ import annotations

from importlib.metadata import entry_points

from groundmap.datasets.errors import UserError

from .base import Method

ENTRY_POINT_GROUP = "groundmap.methods"
_REGISTRY: dict[str, type[Method]] = {}
_plugins_loaded = False
DEFAULT_METHOD = "i20_ratio_global"


def register(cls: type[Method]) -> type[Method]:
    """Class decorator: add a method class to the registry under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__qualname__} has no name")
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"method name {cls.name!r} is registered twice")
    _REGISTRY[cls.name] = cls
    return cls


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
        except Exception as exc:  # a broken plugin must not break the built-ins
            raise UserError(f"method plugin {ep.name!r} ({ep.value}) failed to load: {exc}") from exc
        if not (isinstance(cls, type) and issubclass(cls, Method)):
            raise UserError(f"method plugin {ep.name!r} ({ep.value}) is not a groundmap Method class")
        if not cls.name:
            cls.name = ep.name
        register(cls)


def available() -> dict[str, type[Method]]:
    """All registered method classes by name, built-ins first."""
    _load_plugins()
    return dict(_REGISTRY)


def get(name: str, **config) -> Method:
    """Instantiate the method ``name`` with config overrides."""
    classes = available()
    if name not in classes:
        raise UserError(f"unknown method {name!r}; known: {', '.join(classes)}")
    return classes[name](**config)
