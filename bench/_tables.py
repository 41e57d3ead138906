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
- Search and decision (:mod:`bench._outcomes`): search right, located right,
  ambiguous with the truth among the candidates, false, declined.
- Off-map: false-location rate = share of off-map queries located, copies
  (:mod:`bench._copies`) left out; precision = correct / all located (on-map
  and off-map queries); recall = correct / on-map queries.
- ms per locate: median over the crop's trials; build s: the map's build time.

A method that cannot map the survey is a row of dashes with its reason.
On a free path the split is on a lane / between lanes, not within / between
columns.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd

from ..datasets._atomic import atomic_path
from . import _thesis as thesis
from ._crops import FULL, PART_NAMES
from ._matrix import OFFMAP_SET, QUERIES
from ._outcomes import OUTCOME_HEADERS, OUTCOMES, offmap_outcomes, outcomes, precision
from ._trials import ERROR
from ._truth import BETWEEN, WITHIN

TABLE_TITLES = {
    "5.1": "Table 5.1: all {n} queries",
    "5.2": "Table 5.2: {n} queries {within}",
    "5.3": "Table 5.3: {n} queries {between}",
    "5.4": "Table 5.4: parts of the {n} queries {within}",
}
#: How the split reads: a grid survey's columns, or a free path's lanes.
SPLIT_WORDS = {False: {"within": "within columns", "between": "between columns"},
               True: {"within": "on a lane", "between": "between lanes"}}
MISSING = "—"


def _pct(flags: pd.Series) -> float | None:
    return None if len(flags) == 0 else round(100.0 * float(flags.mean()), 2)


def _stat(values: pd.Series, q: float) -> float | None:
    values = values.dropna()
    return None if len(values) == 0 else round(float(np.quantile(values, q)), 3)


def _ordered(series: pd.Series) -> list:
    return list(pd.unique(series))


def summarize(trials: pd.DataFrame, tolerance_mm: float, *, failures: dict | None = None,
              free_path: bool = False) -> dict:
    """Every number of ``tables.md`` as a JSON-ready dict (``summary.json``).

    Parameters
    ----------
    trials : DataFrame
        One dataset's trials (``trials.csv``, with the judged columns).
    tolerance_mm : float
        The tolerance ``correct`` was derived with (reported, not re-applied).
    failures : dict of str to str, optional
        Methods (labels) that cannot map the survey or failed, and why: their
        cells are dashes.
    free_path : bool
        The survey is a free path: the split reads on a lane / between lanes.
    """
    on = trials[trials["set"] == QUERIES]
    full = on[on["part"] == FULL]
    parts = on[(on["part"] != FULL) & (on["split"] == WITHIN)]
    off = trials[(trials["set"] == OFFMAP_SET) & (trials["part"] == FULL)]
    failures = dict(failures or {})
    method_names = _ordered(trials["method"]) + [m for m in failures if m not in set(trials["method"])]
    crops = _ordered(full["crop"])
    part_names = [p for p in PART_NAMES if p in set(parts["part"])]
    queries = full.drop_duplicates("query")
    subsets = {"5.1": full, "5.2": full[full["split"] == WITHIN], "5.3": full[full["split"] == BETWEEN]}
    tables = {key: {m: {c: _pct(sub[(sub["method"] == m) & (sub["crop"] == c)]["correct"]) for c in crops}
                    for m in method_names} for key, sub in subsets.items()}
    tables["5.4"] = {m: {p: _pct(parts[(parts["method"] == m) & (parts["part"] == p)]["correct"])
                         for p in part_names} for m in method_names}
    details, offmap, decided = {}, {}, {}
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
            if len(cell):
                decided.setdefault(m, {})[c] = outcomes(cell)
            away = off[(off["method"] == m) & (off["crop"] == c)]
            if len(away):
                offmap.setdefault(m, {})[c] = {**offmap_outcomes(away), "precision_pct": precision(cell, away),
                                               "recall_pct": _pct(cell["correct"])}
        details[m] = {"build_s": _stat(rows["build_s"], 0.5), "crops": per_crop}
    return {
        "dataset": str(trials["dataset"].iloc[0]) if len(trials) else "",
        "tolerance_mm": tolerance_mm, "methods": method_names, "crops": crops, "parts": part_names,
        "counts": {"queries": len(queries), WITHIN: int((queries["split"] == WITHIN).sum()),
                   BETWEEN: int((queries["split"] == BETWEEN).sum()),
                   OFFMAP_SET: int(off["query"].nunique())},
        "tables": tables, "details": details, "outcomes": decided, "offmap": offmap,
        "failures": failures, "split_words": SPLIT_WORDS[bool(free_path)], "thesis": thesis.as_dict(),
        "trial_errors": trial_errors(trials),
    }


def trial_errors(trials: pd.DataFrame) -> dict:
    """``{method: [errors, trials]}`` of the methods whose locate raised or gave no number on some trials."""
    errors = (trials["verdict"] == ERROR).groupby(trials["method"], sort=False).agg(["sum", "count"])
    return {m: [int(n), int(total)] for m, (n, total) in errors.iterrows() if n}


def error_notes(errors: dict) -> list[str]:
    """The lines under the tables that count each method's :func:`trial_errors` (none when there are none);
    ``errors`` may also be ``{floor: {method: [errors, trials]}}``, a suite's."""
    if not errors:
        return []
    counts = [(f"`{m}`", n) for m, n in errors.items() if not isinstance(n, dict)]
    counts += [(f"`{m}` on {floor}", n) for floor, per in errors.items() if isinstance(per, dict)
               for m, n in per.items()]
    return ["Trials whose locate raised an error or gave no number (counted as not located):", "",
            *(f"- {name}: {n} of {total}" for name, (n, total) in counts), ""]


def error_warnings(errors: dict, dataset: str) -> list[str]:
    """One warning line per method with :func:`trial_errors` on ``dataset``, for the command to print."""
    return [f"groundmap: warning: {m} raised an error or gave no number on {n} of its {total} trials on "
            f"{dataset}; they count as not located (tables.md lists them)" for m, (n, total) in errors.items()]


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


def _title(summary: dict, key: str, n: int) -> str:
    return TABLE_TITLES[key].format(n=n, **summary.get("split_words", SPLIT_WORDS[False]))


def _percent_table(summary: dict, key: str) -> list[str]:
    columns = summary["parts"] if key == "5.4" else summary["crops"]
    cells = summary["tables"][key]
    failed = summary.get("failures", {})
    with_thesis = any(thesis.thesis_value(key, m, c) for m in summary["methods"] for c in columns)
    header = ["method"]
    for c in columns:
        header += [c, "thesis"] if with_thesis else [c]
    rows = []
    for m in summary["methods"]:
        row = [m]
        for c in columns:
            row.append(MISSING if m in failed else fmt(cells[m][c]))
            if with_thesis:
                row.append(thesis.thesis_value(key, m, c) or "")
        rows.append(row)
    counts = summary["counts"]
    n = {"5.1": counts["queries"], "5.2": counts[WITHIN], "5.3": counts[BETWEEN], "5.4": counts[WITHIN]}[key]
    return [f"## {_title(summary, key, n)}", "", *markdown_table(header, rows)]


def _outcome_table(summary: dict) -> list[str]:
    """Search and decision apart, per method and crop (all on-map queries, full crops)."""
    header = ["method", "crop", *(OUTCOME_HEADERS[k] for k in OUTCOMES), OUTCOME_HEADERS["declined_right"]]
    rows = [[m, c, *(fmt(d[k]) for k in OUTCOMES), fmt(d["declined_right"])]
            for m, per in summary.get("outcomes", {}).items() for c, d in per.items()]
    return ["## Search and decision: all queries, full crops", "",
            "Search right: the best place lies within the tolerance, whatever the verdict. Located right "
            "(the tables above), false (located, wrong) and declined (not located) add up to 100; "
            "ambiguous, truth among: declined as ambiguous with the truth among the candidates; "
            "declined right: declined although the best place was right.", "", *markdown_table(header, rows)]


def _failure_notes(summary: dict) -> list[str]:
    failures = summary.get("failures", {})
    if not failures:
        return []
    return [f"Methods shown as {MISSING}:", "", *(f"- `{m}`: {reason}" for m, reason in failures.items()), ""]


def render_markdown(summary: dict) -> str:
    """``tables.md``: the four thesis tables with the thesis's numbers, then search and decision,
    errors and cost, and off-map."""
    counts = summary["counts"]
    words = summary.get("split_words", SPLIT_WORDS[False])
    failed = summary.get("failures", {})
    lines = [f"# Benchmark: dataset `{summary['dataset']}`", "",
             f"{counts['queries']} queries ({counts[WITHIN]} {words['within']}, {counts[BETWEEN]} "
             f"{words['between']}), {counts[OFFMAP_SET]} off-map queries. Cells are % correct: located within "
             f"{summary['tolerance_mm']:g} mm of the map-relative truth. \"thesis\" columns repeat the "
             "thesis's Tables 5.1–5.4 for its five map types. Generated by `groundmap bench`; "
             "definitions in docs/benchmark.md.", ""]
    keys = ["5.1", "5.2", "5.3"] + (["5.4"] if summary["parts"] else [])
    for key in keys:
        if summary["crops"] or key == "5.4":
            lines += _percent_table(summary, key)
    if summary.get("outcomes"):
        lines += _outcome_table(summary)
    if summary["crops"]:
        lines += ["## Errors and cost: all queries, full crops", "",
                  "Errors of correct locations: map-relative median and 95th percentile, and the "
                  "floor-frame median (includes mosaic drift).", ""]
        header = ["method", "crop", "located %", "correct %", "median mm", "p95 mm", "floor median mm",
                  "ms/locate", "build s"]
        rows = [[m, c, fmt(d["located_pct"]), fmt(d["correct_pct"]), fmt(d["median_error_mm"], 2),
                 fmt(d["p95_error_mm"], 2), fmt(d["floor_median_error_mm"], 2), fmt(d["locate_ms"]),
                 fmt(summary["details"][m]["build_s"])]
                for m in summary["methods"] if m not in failed for c, d in summary["details"][m]["crops"].items()]
        lines += markdown_table(header, rows)
    if summary["offmap"]:
        lines += [f"## Off-map queries ({counts[OFFMAP_SET]})", "",
                  "False locations: % of the off-map queries located, copies left out (views whose texture "
                  "the map also holds; their count, and how many were located, beside). Precision: correct / "
                  "all located (on- and off-map, copies left out). Recall: correct / on-map queries.", ""]
        header = ["method", "crop", "false locations %", "precision %", "recall %", "copies", "copies located"]
        rows = [[m, c, fmt(d["false_location_pct"]), fmt(d["precision_pct"]), fmt(d["recall_pct"]),
                 str(d.get("copies", 0)), str(d.get("copies_located", 0))]
                for m, per in summary["offmap"].items() for c, d in per.items()]
        lines += markdown_table(header, rows)
    return "\n".join(lines + _failure_notes(summary) + error_notes(summary.get("trial_errors", {})))


def write_tables(folder, trials: pd.DataFrame, tolerance_mm: float, *, failures: dict | None = None,
                 free_path: bool = False, provenance: dict | None = None) -> dict:
    """Write ``tables.md`` and ``summary.json`` into ``folder``, atomically; return the summary
    (``failures`` and ``free_path`` as for :func:`summarize`; ``provenance``, from
    :func:`bench._provenance.provenance`, is kept in the summary as it is)."""
    summary = summarize(trials, tolerance_mm, failures=failures, free_path=free_path)
    if provenance is not None:
        summary["provenance"] = provenance
    with atomic_path(folder / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    with atomic_path(folder / "tables.md") as tmp:
        tmp.write_text(render_markdown(summary))
    return summary
