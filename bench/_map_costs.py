"""What each method's map cost on a dataset: its build time by stage and its size in memory.

Written as ``maps.csv`` beside ``trials.csv`` (the map files themselves are
scratch, not committed): one row per method label, read from the map's own
record. Stages are those a map records: ``mosaic_s`` (the method's
``build_map`` up to the mosaic: features, registration, composition) and
``build_s`` (the bench's clock around the whole build, the map's
save excluded). ``map_mb`` is what a loaded map holds: its feature and gray
mosaics and its extra arrays.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..datasets._atomic import atomic_path
from ..errors import UserError
from ..methods._map import GroundMap

MAPS_FILE = "maps.csv"
COLUMNS = ["dataset", "method", "build_s", "mosaic_s", "map_mb"]


def _mb(gmap: GroundMap) -> float:
    arrays = [gmap.features, gmap.gray, *gmap.extras.values()]
    return sum(int(np.prod(a.shape)) * np.dtype(a.dtype).itemsize for a in arrays if a is not None) / 1e6


def map_row(path: Path, dataset: str, method: str) -> dict:
    """The row of the map at ``path`` (its features stay on disk); NaN figures when it is missing."""
    row = dict.fromkeys(COLUMNS, np.nan) | {"dataset": dataset, "method": method}
    try:
        gmap = GroundMap.load(path, lazy_bytes=0)
    except UserError:      # removed or damaged since: the trials stand, the costs are unknown
        return row
    meta = gmap.meta or {}
    return row | {"build_s": (meta.get("bench") or {}).get("build_s", np.nan),
                  "mosaic_s": meta.get("build_s", np.nan), "map_mb": round(_mb(gmap), 3)}


def write_map_costs(folder: Path, rows: list[dict]) -> pd.DataFrame:
    """Write ``folder/maps.csv`` atomically and return it."""
    table = pd.DataFrame(rows, columns=COLUMNS)
    with atomic_path(folder / MAPS_FILE) as tmp:
        table.to_csv(tmp, index=False, float_format="%.6g")
    return table
