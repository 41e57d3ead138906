"""Named variants of a method as data: a base method and the config values it changes.

A variant such as ``i20_ratio_global`` is the ``i20_ratio`` method with the
global mosaic and the robust, calibrated locate: no new class, only other
defaults. :func:`methods._registry.get` makes a preset's method, named after
the preset (the name its maps carry); ``groundmap methods`` lists them.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Preset:
    """A registered method under another name with config overrides.

    Attributes
    ----------
    name : str
        The preset's name (what ``--method`` and the matrix accept, and maps record).
    base : str
        Name of the registered method it configures.
    overrides : dict
        Config values that differ from the base method's defaults; a
        caller's own overrides still win.
    description : str
        One line for ``groundmap methods``.
    """

    name: str
    base: str
    overrides: dict = field(default_factory=dict)
    description: str = ""


#: Beyond the thesis (docs/beyond-the-thesis.md): the same features, globally mosaiced and located
#: robustly, every search decided by the null rule (:mod:`methods.locate._rules`, section 8);
#: ``i20_ratio`` reads the yaw from the phase of its match and also looks at any heading.
_ROBUST = {"mosaic": "global", "robust": True}
PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("i20_ratio_global", "i20_ratio", {**_ROBUST, "yaw_search": "phase", "any_heading": True},
           "I20/I11 on the global pair-graph mosaic; yaw-refined, sub-pixel, any heading, located when the "
           "peak stands out from the search of the query turned by 180° (1% false locations)"),
    Preset("log_global", "log", dict(_ROBUST),
           "LoG map on the global pair-graph mosaic; yaw/scale-refined, located by the turned-query null"),
    Preset("gray17_global", "gray17", dict(_ROBUST),
           "gray-normalized map on the global pair-graph mosaic; yaw/scale-refined, located by the "
           "turned-query null"),
)}
