"""The ``groundmap`` command: one parser (:mod:`._main`), a module for each group of sub-commands.

``record`` with ``info``, ``doctor`` and ``recover`` (:mod:`._record`, :mod:`._info`;
``record synthetic`` in :mod:`._synthetic`), ``import`` (:mod:`._import`),
``export`` (:mod:`._export`), ``methods``, ``map`` and ``locate`` (:mod:`._map`),
``bench`` and ``compare`` (:mod:`._bench`), ``track`` (:mod:`._track`), ``speed``
(:mod:`._speed`), ``tracking-table`` (:mod:`._tracking_table`) and ``report``
(:mod:`._report`). Every option more than one command takes is defined once, in
:mod:`._options` (with the option types; ``--grid`` in :mod:`._grid_options`).
Each command module only parses and prints: the work is a library call with
typed arguments.
"""

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {"main": "._main"})
