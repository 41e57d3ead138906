"""Public names of a subpackage, imported from its private modules on first use.

A subpackage's ``__init__`` lists its few public names and the private module
each lives in; nothing is imported until a name is used, so ``import
groundmap.methods.core`` stays cheap and adds no import circle.
"""

from __future__ import annotations

import importlib


def attach(package: str, exports: dict[str, str]):
    """Module ``__getattr__``, ``__dir__`` and ``__all__`` for ``package``.

    Parameters
    ----------
    package : str
        The subpackage's ``__name__``.
    exports : dict
        Public name → the relative name of the private module that defines it (``"._search"``).

    Returns
    -------
    tuple
        ``(__getattr__, __dir__, __all__)`` to assign in the subpackage's ``__init__``.
    """
    def __getattr__(name: str):
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(exports[name], package), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__, sorted(exports)
