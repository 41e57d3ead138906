"""Imports every built-in method module so that each registers itself.

The order is the listing order of ``groundmap methods``: the thesis's five
map types first, then their beyond-the-thesis variants (``*_global``, also in
``schwartz``), then the two baselines.
"""

from . import schwartz  # noqa: F401  isort: skip
from . import phase_corr  # noqa: F401  isort: skip
from . import orb  # noqa: F401  isort: skip
