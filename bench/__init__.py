"""The benchmark harness: a matrix of datasets × methods run trial by trial, its tables and plots, the suite of floors and the tracking table."""

from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "load_matrix": "._matrix",
    "run_matrix": "._runner",
    "load_suite": "._suite",
    "run_suite": "._suite",
    "compare_runs": "._compare",
    "track_floor": "._tracking_table",
})
