"""Method configs: options nested by concern, which a map depends on, which only a locate does, their checks.

A config holds its options in *groups*, one concern each
(:mod:`methods._options`: the mosaic, the search, the robust refinement, the
located rule, what the map keeps to calibrate it), declared with
:func:`options`, beside a method's own fields (its features). A method's
config holds only the groups it reads. Each group is tagged *build-time*
(the map depends on it) or *locate-time* (only how a picture is located in
a built map: search breadth, yaw grids, the false-location rate); a field
of the config's own is build-time unless declared with :func:`locate_field`,
so a forgotten tag costs a rebuild, never a map answered with the wrong
options. A map is identified by its method and build fields
(:func:`build_identity`): the bench builds one map for every locate variant
of a method, and anything computed at locate time from a map (located
thresholds) is keyed on the locate fields it depends on (:func:`locate_values`).

Users write options flat (``--set coarse_levels=1``, ``methods.get(name,
coarse_levels=1)``, a map file's saved config): every option's name is
unique across a config's groups, so :func:`flat_fields` maps it to its group
and :func:`configured` applies flat overrides, refusing a name the method
does not read.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Config:
...     sigma: float = 1.0                     # build-time: the map's features
...     candidates: int = locate_field(4)      # locate-time
>>> build_values(Config()), locate_values(Config())
({'sigma': 1.0}, {'candidates': 4})
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math

import numpy as np

from ..errors import UserError

BUILD, LOCATE = "build", "locate"


def locate_field(default, **options):
    """A dataclass field that only locating depends on (a map built with any value serves).

    Parameters
    ----------
    default
        The field's default value.
    **options
        Passed on to :func:`dataclasses.field`.
    """
    return dataclasses.field(default=default, metadata={"stage": LOCATE}, **options)


def options(group: type, **defaults):
    """A config field holding the option group ``group`` (a frozen dataclass with a ``stage``).

    Parameters
    ----------
    group : type
        The group's class; its ``stage`` (:data:`BUILD` or :data:`LOCATE`)
        tags every option in it.
    **defaults
        This config's own defaults for some of the group's options (as
        ``phase_corr`` halves its map once).
    """
    return dataclasses.field(default_factory=functools.partial(group, **defaults), metadata={"group": group})


def stage_of(field: dataclasses.Field) -> str:
    """:data:`BUILD` or :data:`LOCATE`: when a config's own ``field`` matters."""
    return field.metadata.get("stage", BUILD)


def groups(config_type: type) -> dict[str, type]:
    """The option groups of a config class: attribute name → group class."""
    return {f.name: f.metadata["group"] for f in dataclasses.fields(config_type) if "group" in f.metadata}


def flat_fields(config_type: type) -> dict[str, tuple[str | None, dataclasses.Field, str]]:
    """Every option of a config class by its flat name: ``(group attribute or None, field, stage)``."""
    found = {}
    for f in dataclasses.fields(config_type):
        group = f.metadata.get("group")
        members = [(f.name, g, group.stage) for g in dataclasses.fields(group)] if group else [(None, f, stage_of(f))]
        for member in members:
            if member[1].name in found:
                raise TypeError(f"{config_type.__name__}: option {member[1].name!r} is in two groups")
            found[member[1].name] = member
    return found


def option_values(config, stage: str | None = None) -> dict:
    """The options of ``config`` by flat name (those of ``stage`` only, if given)."""
    if config is None or not dataclasses.is_dataclass(config):
        return {}
    return {name: getattr(config if owner is None else getattr(config, owner), name)
            for name, (owner, _, when) in flat_fields(type(config)).items() if stage in (None, when)}


def flat_values(config, stage: str | None = None) -> dict:
    """:func:`option_values` as plain JSON values: tuples become lists, as in a saved map."""
    return json.loads(json.dumps(option_values(config, stage)))


def configured(config, overrides: dict, method: str):
    """``config`` with flat ``overrides`` (each typed as its field, :func:`typed_value`) put in their groups;
    a group may also be given whole (``search=SearchOptions(...)``).

    Raises
    ------
    UserError
        One line naming the first option ``method`` does not read, and the options it does.
    """
    table, nested = flat_fields(type(config)), groups(type(config))
    unread = sorted(set(overrides) - set(table) - set(nested))
    if unread:
        raise UserError(f"method {method!r} does not read option {unread[0]!r}; its options: "
                        f"{', '.join(sorted(table)) or 'none'}")
    try:
        typed = {key: typed_value(table[key][1], value) for key, value in overrides.items() if key in table}
    except UserError as exc:
        raise UserError(f"method {method!r}: {exc}") from None
    top = {key: value for key, value in typed.items() if table[key][0] is None}
    for name in nested:
        group = overrides.get(name, getattr(config, name))
        mine = {key: value for key, value in typed.items() if table[key][0] == name}
        if mine or name in overrides:
            top[name] = dataclasses.replace(group, **mine)
    return dataclasses.replace(config, **top)


def build_values(config) -> dict:
    """The build-time fields of ``config`` (a dataclass instance) as plain JSON values."""
    return flat_values(config, BUILD)


def locate_values(config) -> dict:
    """The locate-time fields of ``config`` as plain JSON values."""
    return flat_values(config, LOCATE)


def build_identity(method: str, config) -> str:
    """Short digest of a method name and its build-time fields: maps with the same one are the same map."""
    text = json.dumps({"method": method, "build": build_values(config)}, sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def locate_identity(config) -> str:
    """Short digest of the locate-time fields of ``config``: what a result computed from a map at
    locate time (a located threshold) depends on besides the map."""
    text = json.dumps(locate_values(config), sort_keys=True)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def whole_number(name: str, value, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int if it is a whole number (not a bool) in ``[low, high]``; else a UserError.

    Parameters
    ----------
    name : str
        The option's name, for the message.
    value
        What the user gave.
    low, high : int, optional
        Inclusive bounds.
    """
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer))
            or (low is not None and value < low) or (high is not None and value > high)):
        if low is not None and high is not None:
            wanted = f"in {low}..{high}"
        elif low is not None:
            wanted = f">= {low}"
        else:
            wanted = f"<= {high}" if high is not None else ""
        raise UserError(f"{name}={value!r}: need a whole number {wanted}".rstrip())
    return int(value)


def flag(name: str, value) -> bool:
    """``value`` if it is a bool; else a UserError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise UserError(f"{name}={value!r}: need true or false")
    return bool(value)


def number(name: str, value) -> float:
    """``value`` as a float if it is a finite real number (not a bool); else a UserError naming ``name``."""
    if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating))
            or not math.isfinite(value)):
        raise UserError(f"{name}={value!r}: need a finite number")
    return float(value)


def typed_value(field: dataclasses.Field, value):
    """``value`` for ``field`` checked against the field's type, as ``--set`` types it on the command line.

    A library call such as ``methods.get("i20_ratio", sigma1="abc")`` must fail
    as the command line does, with the field and what it takes, not deep in
    NumPy. Whole numbers stand for floats (``2`` for ``2.0``); ranges are the
    config's own ``__post_init__`` checks.

    Raises
    ------
    UserError
        Naming the field, the value and the type it needs.
    """
    kind = str(field.type).split("[")[0].strip()
    if kind == "bool":
        return flag(field.name, value)
    if kind == "int":
        return whole_number(field.name, value)
    if kind == "float":
        return number(field.name, value)
    if kind == "str" and not isinstance(value, str):
        raise UserError(f"{field.name}={value!r}: need text (the default is {field.default!r})")
    if kind in ("tuple", "list") and not isinstance(value, (tuple, list, np.ndarray)):
        raise UserError(f"{field.name}={value!r}: need a list (the default is {list(field.default)!r})")
    return value
