"""The fair comparison: at the default method's own false rate, the recall of each thesis method with
its score threshold chosen per floor on the test set itself.

A thesis method never declines on its own terms, so the fairest comparison
gives it, on every floor, the best threshold on its score that makes no more
false answers than the default makes with its own decision. Everything comes
from the trial rows of one crop:

- an answer is every query of the floor's sets (normal, hard, off-map; the
  off-map copies of :mod:`bench._copies` left out);
- a false answer is a kept answer whose best place is wrong, or any kept
  off-map answer; the false rate = false answers / all answers;
- recall = kept answers whose best place is right / on-map queries.

The default keeps its ``located`` answers; a thesis method keeps the answers
whose score reaches its threshold, the lowest threshold whose false rate is
at most the default's (every answer of a tied score goes together).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from . import _thesis as thesis
from ._matrix import OFFMAP_SET
from ._tables import fmt, markdown_table


def _answers(rows: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """The rows that count as answers, whether each is on the map, and whether its best place is right."""
    kept = rows[~rows["copy"].astype(bool)]
    on_map = (kept["set"] != OFFMAP_SET).to_numpy()
    return kept, on_map, kept["search_right"].to_numpy(bool) & on_map


def own_decision(rows: pd.DataFrame) -> tuple[float, float]:
    """``(false rate, recall)`` in % of the method's own ``located`` decision on ``rows``."""
    kept, on_map, right = _answers(rows)
    located = kept["located"].to_numpy(bool)
    total, on = max(len(kept), 1), max(int(on_map.sum()), 1)
    return 100.0 * float((located & ~right).sum()) / total, 100.0 * float((located & right).sum()) / on


def recall_at_false_rate(rows: pd.DataFrame, false_pct: float) -> float:
    """Recall (%) of ``rows`` kept by the best threshold on ``score`` whose false rate is at most ``false_pct``."""
    kept, on_map, right = _answers(rows)
    if not len(kept):
        return 0.0
    order = np.argsort(-kept["score"].to_numpy(float), kind="stable")
    scores = kept["score"].to_numpy(float)[order]
    hits, wrong = np.cumsum(right[order]), np.cumsum(~right[order])
    ends = np.r_[scores[1:] != scores[:-1], True]           # a threshold keeps a whole tied run
    allowed = wrong[ends] <= false_pct / 100.0 * len(kept) + 1e-9
    best = hits[ends][allowed].max() if allowed.any() else 0
    return 100.0 * float(best) / max(int(on_map.sum()), 1)


def fair_recall(floors: dict[str, pd.DataFrame], methods: list[str], crop: str, default: str) -> dict:
    """``{floor: {"false_pct", "recall_pct", "rivals": {thesis method: recall %}}}`` at ``crop``; empty
    when ``default`` is not among ``methods``."""
    rivals = [m for m in methods if m in thesis.TABLES["5.1"] and m != default]
    if default not in methods or not rivals:
        return {}
    out = {}
    for floor, trials in floors.items():
        cell = trials[trials["crop"] == crop]
        mine = cell[cell["method"] == default]
        if not len(mine):
            continue
        false_pct, recall = own_decision(mine)
        out[floor] = {"false_pct": round(false_pct, 2), "recall_pct": round(recall, 2),
                      "rivals": {m: round(recall_at_false_rate(cell[cell["method"] == m], false_pct), 2)
                                 for m in rivals if (cell["method"] == m).any()}}
    return out


def fair_recall_table(comparison: dict, default: str, crop: str) -> list[str]:
    """Markdown lines of :func:`fair_recall`; a thesis method's recall above the default's is bold."""
    if not comparison:
        return []
    rivals = list(dict.fromkeys(m for c in comparison.values() for m in c["rivals"]))
    rows = []
    for floor, c in comparison.items():
        cells = [f"**{fmt(c['rivals'][m])}**" if c["rivals"].get(m, -1) > c["recall_pct"] else fmt(c["rivals"].get(m))
                 for m in rivals]
        rows.append([floor, fmt(c["false_pct"]), fmt(c["recall_pct"]), *cells])
    return [f"## At `{default}`'s own false rate: recall of each thesis method, its threshold chosen per floor",
            "", f"Crop {crop}; normal + hard + off-map queries of each floor (copies left out). The default keeps "
            "its located answers; each thesis method keeps the answers whose score reaches the lowest "
            "threshold that makes no larger share of false answers, chosen on the test set itself (the "
            "fairest comparison for a method that never declines). Bold: a thesis method above the default.",
            "", *markdown_table(["floor", f"{default} false %", f"{default} recall %",
                                 *(f"{m} recall %" for m in rivals)], rows)]
