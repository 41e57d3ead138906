"""Search and decision apart: what became of each query, counted from the trial rows.

The best place of every query is stored whatever the method decided, so
each on-map query has one of these outcomes (percentages of the on-map
queries of a cell):

- ``search_right``: the best place is right (within the tolerance), whatever
  the verdict;
- ``located_right``: located and right (``correct``, the thesis's measure);
- ``false``: located and wrong;
- ``declined``: not located (``ambiguous``, ``not_found`` or ``window_edge``);
  ``located_right + false + declined = 100``;
- ``declined_right``: declined although the best place was right;
- ``ambiguous_truth``: ``ambiguous`` with the truth among its candidates (a
  part of ``declined``).

Off-map views whose texture the map also holds are copies
(:mod:`bench._copies`): they are counted apart and never as false locations.
"""

from __future__ import annotations

import pandas as pd

from ._matrix import OFFMAP_SET

AMBIGUOUS = "ambiguous"
OUTCOMES = ("search_right", "located_right", "ambiguous_truth", "false", "declined")
OUTCOME_HEADERS = {"search_right": "search right %", "located_right": "located right %",
                   "ambiguous_truth": "ambiguous, truth among %", "false": "false %", "declined": "declined %",
                   "declined_right": "declined right %"}


def _pct(flags: pd.Series) -> float | None:
    return None if len(flags) == 0 else round(100.0 * float(flags.mean()), 2)


def outcomes(rows: pd.DataFrame) -> dict:
    """The outcome percentages of on-map ``rows`` (one method, one cell), None for an empty cell."""
    located = rows["located"].astype(bool)
    right = rows["search_right"].astype(bool)
    ambiguous = rows["verdict"] == AMBIGUOUS
    return {"queries": int(len(rows)),
            "search_right": _pct(right), "located_right": _pct(located & right),
            "ambiguous_truth": _pct(ambiguous & rows["truth_in_candidates"].astype(bool)),
            "false": _pct(located & ~right), "declined": _pct(~located), "declined_right": _pct(~located & right)}


def offmap_outcomes(rows: pd.DataFrame) -> dict:
    """Off-map ``rows`` of one cell: views that are not copies, the % of them located, and the copies."""
    copy = rows["copy"].astype(bool)
    away = rows[~copy]
    return {"views": int(len(away)), "false_location_pct": _pct(away["located"].astype(bool)),
            "copies": int(copy.sum()), "copies_located": int((rows["located"].astype(bool) & copy).sum())}


def precision(on_map: pd.DataFrame, off_map: pd.DataFrame) -> float | None:
    """Correct / all located answers, on-map and off-map (copies left out), in %."""
    away = off_map[~off_map["copy"].astype(bool)]
    claimed = int(on_map["located"].astype(bool).sum() + away["located"].astype(bool).sum())
    return round(100.0 * int(on_map["correct"].astype(bool).sum()) / claimed, 2) if claimed else None


def split_sets(rows: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(on-map rows, off-map rows)``."""
    off = rows["set"] == OFFMAP_SET
    return rows[~off], rows[off]
