"""Imports every built-in method module so that each registers itself.

The order is the listing order of ``groundmap methods``: the thesis's five
map types first, then their beyond-the-thesis variants (``*_global``, also in
``schwartz``), then the two baselines.
"""

from . import _schwartz as schwartz  # noqa: F401  isort: skip
from . import _phase_corr as phase_corr  # noqa: F401  isort: skip
from . import _orb as orb  # noqa: F401  isort: skip
