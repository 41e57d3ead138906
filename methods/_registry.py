"""The visible registry of methods (name → class) and presets, plus third-party entry points.

Built-in methods register themselves with :func:`register` when their module
is imported (``methods/__init__.py`` imports them all); presets
(:mod:`methods._presets`) are a base method with other config defaults.
Third-party packages add classes through the ``groundmap.methods``
entry-point group, loaded on first use; one that fails to load, names a class
of another name, or shares its name with another entry point (both are then
skipped: which one wins would depend on the install order) is skipped with one
warning naming its entry point, so the others keep working. Only the
command's own process warns; its worker processes load the same plugins
silently.

The registry knows a method by its contract (:class:`MethodClass`), not by the
base class, so that :mod:`methods._base` can look methods up here
(``Method.from_map``) without an import circle.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import warnings
from importlib.metadata import entry_points
from typing import Protocol, runtime_checkable

from ..errors import UserError
from ._config import option_values
from ._presets import PRESETS

ENTRY_POINT_GROUP = "groundmap.methods"
_REGISTRY: dict[str, type] = {}
_plugins_loaded = False
DEFAULT_METHOD = "i20_ratio_global"


class PluginWarning(UserWarning):
    """A method plugin could not be loaded and was skipped."""


@runtime_checkable
class MethodClass(Protocol):
    """What the registry needs of a method class: the phases and map checks of ``methods.base.Method``
    (every subclass of it has them; a plugin is expected to subclass it)."""

    def build_map(self, survey, *, tiling=..., scheduler=None): ...

    def locate(self, gmap, image, *, near=None, radius_px=None, candidates=1): ...

    def check_map(self, gmap): ...

    def map_identity(self): ...

    def config_dict(self): ...


def register(cls: type) -> type:
    """Class decorator: add a method class to the registry under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__qualname__} has no name")
    if cls.name in PRESETS or (cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls):
        raise ValueError(f"method name {cls.name!r} is registered twice")
    _REGISTRY[cls.name] = cls
    return cls


def _load_plugin(ep) -> None:
    cls = ep.load()
    if not (isinstance(cls, type) and issubclass(cls, MethodClass)
            and dataclasses.is_dataclass(getattr(cls, "Config", None))):
        raise TypeError("not a groundmap Method class")
    if not cls.name:
        cls.name = ep.name
    if cls.name != ep.name:
        raise TypeError(f"its class is named {cls.name!r}; name the entry point as the method")
    register(cls)


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    by_name: dict[str, list] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        same = by_name.setdefault(ep.name, [])
        if all(other.value != ep.value for other in same):   # one entry point installed twice is loaded once
            same.append(ep)
    for eps in by_name.values():
        try:
            if len(eps) > 1:
                raise TypeError("they share one name, and which one wins would depend on the install order; "
                                "uninstall all but one")
            _load_plugin(eps[0])
        except Exception as exc:  # a broken plugin must not break the built-ins or the other plugins
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            named = " and ".join(f"{ep.name} = {ep.value}" for ep in eps)
            if multiprocessing.parent_process() is None:   # the command said it; its workers need not
                warnings.warn(f"skipping method plugin{'s' * (len(eps) > 1)} {named} ({ENTRY_POINT_GROUP}): "
                              f"{reason}", PluginWarning, stacklevel=3)


def available() -> dict[str, type]:
    """All registered method classes by name, built-ins first (presets: :func:`names`)."""
    _load_plugins()
    return dict(_REGISTRY)


def names() -> list[str]:
    """Every name :func:`get` accepts: the registered methods, then the presets."""
    return [*available(), *PRESETS]


def _method_class(name: str) -> type:
    classes = available()
    base = PRESETS[name].base if name in PRESETS else name
    if base not in classes:
        raise UserError(f"unknown method {name!r}; known: {', '.join(names())}")
    return classes[base]


def get(name: str, **config):
    """Instantiate the method or preset ``name`` with config overrides (over a preset's own)."""
    cls = _method_class(name)
    if name not in PRESETS:
        return cls(**config)
    preset = PRESETS[name]
    method = cls.__new__(cls)
    # named before its config is checked, so that messages and the maps it builds carry the preset's name
    method.name, method.description = preset.name, preset.description
    method.__init__(**{**preset.overrides, **config})
    return method


def saved_options(name: str, config: dict) -> dict:
    """The options of a map file's saved ``config`` that method ``name`` reads (all of them, if it is
    not installed): files saved before options were grouped also record options their method did not
    read (``phase_corr`` those of the whole Schwartz family), which never mattered."""
    try:
        known = describe(name)[1]
    except UserError:
        return config
    return {key: value for key, value in config.items() if key in known}


def describe(name: str) -> tuple[str, dict]:
    """The one-line description and the config defaults (with a preset's overrides) of ``name``."""
    cls = _method_class(name)
    defaults = option_values(cls.Config())
    if name not in PRESETS:
        return cls.description, defaults
    preset = PRESETS[name]
    return preset.description, {**defaults, **preset.overrides}
