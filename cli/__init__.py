"""The ``groundmap`` command: one parser, a module for each group of sub-commands.

``record``, ``import``, ``info``/``export``/``doctor``/``recover``, ``map``,
``locate``, ``track``, ``bench``/``compare``, ``speed``, ``tracking-table`` and
``report``; the option types and option groups they share are in one module
(:mod:`._options`). Each command module only parses and prints: the work is done
by the library functions it calls.
"""

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {"main": "._main"})
