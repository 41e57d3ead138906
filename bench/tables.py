"""Metrics from the trial rows: the thesis's Tables 5.1–5.4 and the numbers beside them.

Everything here is computed from ``trials.csv`` alone (raw rows first,
metrics after). Definitions:

- Tables 5.1/5.2/5.3: % correct of full crops over all / within-column /
  between-column queries; Table 5.4: % correct of the top/middle/bottom parts
  of the within-column queries.
- Errors: median and 95th percentile of the map-relative error of *correct*
  locations, and the median floor-frame error of those same locations (it
  includes mosaic drift).
- Located rate: share of on-map queries for which the method claimed a place.
- Off-map: false-location rate = share of off-map queries located;
  precision = correct / all located (on-map and off-map queries);
  recall = correct / on-map queries.
- ms per locate: median over the crop's trials; build s: the map's build time.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from groundmap.datasets.atomic import atomic_path

from . import thesis
from .crops import FULL, PART_NAMES
from .matrix import OFFMAP_SET, QUERIES
from .truth import BETWEEN, WITHIN

TABLE_TITLES = {
    "5.1": "Table 5.1: all {n} queries",
    "5.2": "Table 5.2: {n} queries within columns",
    "5.3": "Table 5.3: {n} queries between columns",
    "5.4": "Table 5.4: parts of the {n} queries within columns",
}


def _pct(flags: pd.Series) -> float | None:
    return None if len(flags) == 0 else round(100.0 * float(flags.mean()), 2)


def _stat(values: pd.Series, q: float) -> float | None:
    values = values.dropna()
    return None if len(values) == 0 else round(float(np.quantile(values, q)), 3)


def _ordered(series: pd.Series) -> list:
    return list(pd.unique(series))


def summarize(trials: pd.DataFrame, tolerance_mm: float) -> dict:
    """Every number of ``tables.md`` as a JSON-ready dict (``summary.json``).

    Parameters
    ----------
    trials : DataFrame
        One dataset's trials (``trials.csv``, with ``correct``).
    tolerance_mm : float
        The tolerance ``correct`` was derived with (reported, not re-applied).
    """
    on = trials[trials["set"] == QUERIES]
    full = on[on["part"] == FULL]
    parts = on[(on["part"] != FULL) & (on["split"] == WITHIN)]
    off = trials[(trials["set"] == OFFMAP_SET) & (trials["part"] == FULL)]
    method_names = _ordered(trials["method"])
    crops = _ordered(full["crop"])
    part_names = [p for p in PART_NAMES if p in set(parts["part"])]
    queries = full.drop_duplicates("query")
    subsets = {"5.1": full, "5.2": full[full["split"] == WITHIN], "5.3": full[full["split"] == BETWEEN]}
    tables = {key: {m: {c: _pct(sub[(sub["method"] == m) & (sub["crop"] == c)]["correct"]) for c in crops}
                    for m in method_names} for key, sub in subsets.items()}
    tables["5.4"] = {m: {p: _pct(parts[(parts["method"] == m) & (parts["part"] == p)]["correct"])
                         for p in part_names} for m in method_names}
    details, offmap = {}, {}
    for m in method_names:
        rows = trials[trials["method"] == m]
        per_crop = {}
        for c in crops:
            cell = full[(full["method"] == m) & (full["crop"] == c)]
            good = cell[cell["correct"]]
            per_crop[c] = {"located_pct": _pct(cell["located"]), "correct_pct": _pct(cell["correct"]),
                           "median_error_mm": _stat(good["error_mm"], 0.5),
                           "p95_error_mm": _stat(good["error_mm"], 0.95),
                           "floor_median_error_mm": _stat(good["floor_error_mm"], 0.5),
                           "locate_ms": _stat(cell["locate_ms"], 0.5)}
            away = off[(off["method"] == m) & (off["crop"] == c)]
            if len(away):
                claimed = int(cell["located"].sum() + away["located"].sum())
                hits = int(cell["correct"].sum())
                offmap.setdefault(m, {})[c] = {
                    "false_location_pct": _pct(away["located"]),
                    "precision_pct": round(100.0 * hits / claimed, 2) if claimed else None,
                    "recall_pct": _pct(cell["correct"])}
        details[m] = {"build_s": _stat(rows["build_s"], 0.5), "crops": per_crop}
    return {
        "dataset": str(trials["dataset"].iloc[0]) if len(trials) else "",
        "tolerance_mm": tolerance_mm, "methods": method_names, "crops": crops, "parts": part_names,
        "counts": {"queries": len(queries), WITHIN: int((queries["split"] == WITHIN).sum()),
                   BETWEEN: int((queries["split"] == BETWEEN).sum()),
                   OFFMAP_SET: int(off["query"].nunique())},
        "tables": tables, "details": details, "offmap": offmap, "thesis": thesis.as_dict(),
    }


def fmt(value, digits: int = 1) -> str:
    """A cell: the number rounded, or an en dash when there is none."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    return f"{value:.{digits}f}"


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """Lines of a markdown table (first column left-aligned, the rest right-aligned)."""
    align = ["---"] + ["---:"] * (len(header) - 1)
    return ["| " + " | ".join(header) + " |", "| " + " | ".join(align) + " |",
            *("| " + " | ".join(r) + " |" for r in rows), ""]


def _percent_table(summary: dict, key: str) -> list[str]:
    columns = summary["parts"] if key == "5.4" else summary["crops"]
    cells = summary["tables"][key]
    with_thesis = any(thesis.thesis_value(key, m, c) for m in summary["methods"] for c in columns)
    header = ["method"]
    for c in columns:
        header += [c, "thesis"] if with_thesis else [c]
    rows = []
    for m in summary["methods"]:
        row = [m]
        for c in columns:
            row.append(fmt(cells[m][c]))
            if with_thesis:
                row.append(thesis.thesis_value(key, m, c) or "")
        rows.append(row)
    counts = summary["counts"]
    n = {"5.1": counts["queries"], "5.2": counts[WITHIN], "5.3": counts[BETWEEN], "5.4": counts[WITHIN]}[key]
    return [f"## {TABLE_TITLES[key].format(n=n)}", "", *markdown_table(header, rows)]


def render_markdown(summary: dict) -> str:
    """``tables.md``: the four thesis tables with the thesis's numbers, then errors, cost and off-map."""
    counts = summary["counts"]
    lines = [f"# Benchmark: dataset `{summary['dataset']}`", "",
             f"{counts['queries']} queries ({counts[WITHIN]} within columns, {counts[BETWEEN]} between), "
             f"{counts[OFFMAP_SET]} off-map queries. Cells are % correct: located within "
             f"{summary['tolerance_mm']:g} mm of the map-relative truth. \"thesis\" columns repeat the "
             "thesis's Tables 5.1–5.4 for its five map types. Generated by `groundmap bench`; "
             "definitions in docs/benchmark.md.", ""]
    keys = ["5.1", "5.2", "5.3"] + (["5.4"] if summary["parts"] else [])
    for key in keys:
        if summary["crops"] or key == "5.4":
            lines += _percent_table(summary, key)
    if summary["crops"]:
        lines += ["## Errors and cost: all queries, full crops", "",
                  "Errors of correct locations: map-relative median and 95th percentile, and the "
                  "floor-frame median (includes mosaic drift).", ""]
        header = ["method", "crop", "located %", "correct %", "median mm", "p95 mm", "floor median mm",
                  "ms/locate", "build s"]
        rows = [[m, c, fmt(d["located_pct"]), fmt(d["correct_pct"]), fmt(d["median_error_mm"], 2),
                 fmt(d["p95_error_mm"], 2), fmt(d["floor_median_error_mm"], 2), fmt(d["locate_ms"]),
                 fmt(summary["details"][m]["build_s"])]
                for m in summary["methods"] for c, d in summary["details"][m]["crops"].items()]
        lines += markdown_table(header, rows)
    if summary["offmap"]:
        lines += [f"## Off-map queries ({counts[OFFMAP_SET]})", "",
                  "False locations: % of off-map queries located. Precision: correct / all located "
                  "(on- and off-map). Recall: correct / on-map queries.", ""]
        header = ["method", "crop", "false locations %", "precision %", "recall %"]
        rows = [[m, c, fmt(d["false_location_pct"]), fmt(d["precision_pct"]), fmt(d["recall_pct"])]
                for m, per in summary["offmap"].items() for c, d in per.items()]
        lines += markdown_table(header, rows)
    return "\n".join(lines)


def write_tables(folder, trials: pd.DataFrame, tolerance_mm: float) -> dict:
    """Write ``tables.md`` and ``summary.json`` into ``folder``, atomically; return the summary."""
    summary = summarize(trials, tolerance_mm)
    with atomic_path(folder / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    with atomic_path(folder / "tables.md") as tmp:
        tmp.write_text(render_markdown(summary))
    return summary
