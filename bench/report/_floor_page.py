"""A floor's page: the thesis's tables, search and decision, thresholds, the error curve,
precision–recall, accuracy against time, off-map, and the estimates drawn on the map.

The numbers of a plain bench run's tables are its ``summary.json``'s; a
suite floor has no summary of its own, so its tables are computed from its
``trials.csv`` (:mod:`bench.report._metrics`) with the same definitions.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .._matrix import OFFMAP_SET
from .._outcomes import OUTCOME_HEADERS, OUTCOMES, offmap_outcomes, precision
from .._tables import SPLIT_WORDS, TABLE_TITLES
from . import _charts as charts
from . import _metrics as metrics
from ._html import image, missing
from ._pages import Page, floor_page, method_page
from ._runs import BenchRun, Floor
from ._tables import Cell, Table

ANGLE_WHY = "this run's trials.csv predates the true_yaw column (the query's heading in the map); runs of " \
            "groundmap bench write it"


def headline_crop(floor: Floor, preferred: str | None) -> str:
    """The crop the index and the single-crop plots show: ``preferred`` (the suite's leaderboard crop)
    when the floor has it, else its first."""
    return preferred if preferred in floor.crops else floor.crops[0]


def _method(label: str) -> Cell:
    return Cell(label, method_page(label))


def _thesis_tables(floor: Floor) -> list[Table]:
    """Tables 5.1–5.4 of a bench run, from its summary, the thesis's numbers beside."""
    s = floor.summary
    words, counts = s.get("split_words", SPLIT_WORDS[False]), s["counts"]
    n = {"5.1": counts["queries"], "5.2": counts["within"], "5.3": counts["between"], "5.4": counts["within"]}
    out = []
    for key in ("5.1", "5.2", "5.3", "5.4"):
        columns = s["parts"] if key == "5.4" else s["crops"]
        if not columns:
            continue
        thesis = s.get("thesis", {}).get(key, {})
        header = ["method"] + [h for c in columns for h in (f"{c} %", f"{c} thesis")]
        rows = [[_method(m)] + [v for c in columns for v in (s["tables"][key][m].get(c), thesis.get(m, {}).get(c))]
                for m in s["methods"] if m in s["tables"][key]]
        out.append(Table(f"table-{key}", TABLE_TITLES[key].format(n=n[key], **words), header, rows,
                         "% correct: located within the tolerance of the map-relative truth; thesis: the thesis's "
                         "own number for its map type (blank: not in the thesis)."))
    return out


def _set_tables(floor: Floor) -> list[Table]:
    """A suite floor's normal and hard sets in the form of Table 5.1 (methods × crops, % correct)."""
    trials = floor.trials
    out = []
    for key, name in metrics.SET_NAMES.items():
        n = int(trials.loc[trials["set"] == key, "query"].nunique())
        rows = [[_method(m)] + [metrics.set_correct(floor.cell(m, c), key) for c in floor.crops] for m in floor.methods]
        out.append(Table(f"set-{name}", f"{name}: all {n} queries (the form of Table 5.1)",
                         ["method"] + [f"{c} %" for c in floor.crops], rows, "% correct."))
    return out


def _outcome_table(floor: Floor) -> Table:
    header = ["method", "crop", *(OUTCOME_HEADERS[k] for k in OUTCOMES), OUTCOME_HEADERS["declined_right"]]
    rows = []
    for m in floor.methods:
        for c in floor.crops:
            d = ((floor.summary.get("outcomes", {}).get(m, {}).get(c)) if floor.summary
                 else metrics.cell_outcomes(floor.cell(m, c)))
            if d:
                rows.append([_method(m), c, *(d[k] for k in OUTCOMES), d["declined_right"]])
    return Table("decisions", "Search and decision apart: on-map queries, full crops", header, rows,
                 "Search right: the best place lies within the tolerance, whatever the verdict. Located right, "
                 "false and declined add up to 100.")


def _threshold_table(floor: Floor) -> Table:
    rows = []
    for m in floor.methods:
        for c in floor.crops:
            mine = metrics.on_map(floor.cell(m, c))
            if len(mine):
                rows.append([_method(m), c, len(mine), *metrics.threshold_row(mine).values()])
    angles = ([f"within {max(metrics.THRESHOLDS_MM):g} mm and {deg:g}° %" for deg in metrics.THRESHOLDS_DEG]
              if metrics.has_yaw_truth(floor.trials) else [])
    return Table("thresholds", "Share of on-map queries located within fixed thresholds",
                 ["method", "crop", "queries", *(f"within {mm:g} mm %" for mm in metrics.THRESHOLDS_MM), *angles],
                 rows, "A declined query is never within; the heading's error is the answer's yaw against the "
                       "query's true heading in the map (a method that reads no yaw answers 0), counted only "
                       "where the place is within 10 mm too. Computed from trials.csv (full crops, both "
                       "on-map sets).")


def _offmap_row(floor: Floor, m: str, c: str) -> list | None:
    if floor.summary:
        d = floor.summary.get("offmap", {}).get(m, {}).get(c)
        return d and [d["false_location_pct"], d["precision_pct"], d["recall_pct"], d["copies"], d["copies_located"]]
    rows = floor.cell(m, c)
    on, off = rows[rows["set"] != OFFMAP_SET], rows[rows["set"] == OFFMAP_SET]
    if not len(off):
        return None
    away = offmap_outcomes(off)
    return [away["false_location_pct"], precision(on, off), metrics.pct(on["correct"]), away["copies"],
            away["copies_located"]]


def _offmap_table(floor: Floor) -> Table:
    rows = [[_method(m), c, *row] for m in floor.methods for c in floor.crops
            for row in [_offmap_row(floor, m, c)] if row]
    return Table("offmap", "Off-map queries: false locations, precision and recall",
                 ["method", "crop", "false locations %", "precision %", "recall %", "copies", "copies located"],
                 rows, "Copies (views whose texture the map also holds) are left out and counted beside.")


def _cost_table(floor: Floor) -> Table:
    rows = []
    for m in floor.methods:
        for c in floor.crops:
            d = floor.summary["details"].get(m, {}).get("crops", {}).get(c) if floor.summary else None
            if floor.summary and d:
                rows.append([_method(m), c, d["correct_pct"], d["median_error_mm"], d["p95_error_mm"],
                             d["locate_ms"], floor.summary["details"][m]["build_s"]])
            elif not floor.summary:
                good = metrics.on_map(floor.cell(m, c))
                errors = good.loc[good["correct"].astype(bool), "error_mm"].dropna()
                cost = metrics.cost(floor.cell(m, c))
                rows.append([_method(m), c, metrics.pct(good["correct"]),
                             round(float(errors.median()), 3) if len(errors) else None,
                             round(float(errors.quantile(0.95)), 3) if len(errors) else None,
                             cost["locate_ms_median"], cost["build_s"]])
    return Table("cost", "Errors of correct locations, and cost",
                 ["method", "crop", "correct %", "median mm", "p95 mm", "ms/locate (median)", "build s"], rows,
                 "Timings are the run's own, from whatever else the machine was doing then.")


def _estimate_rows(floor: Floor, crop: str) -> list[dict]:
    rows = floor.trials[(floor.trials["crop"] == crop) & (floor.trials["part"] == "full")]
    located, right = rows["located"].astype(bool), rows["search_right"].astype(bool)
    off = rows["set"] == OFFMAP_SET
    outcome = np.where(off, np.where(located, "off-map, located", "off-map, declined"),
                       np.where(located & right, "located right", np.where(located, "false", "declined")))
    keep = rows[["method", "set", "query", "verdict", "error_mm", "true_x_m", "true_y_m", "est_x_m", "est_y_m"]]
    records = keep.round(4).astype(object).where(keep.notna(), None).to_dict("records")
    for record, text in zip(records, outcome):
        record["outcome"] = str(text)
    return records


def _pictures(floor: Floor, out: Path) -> list[str]:
    figures = floor.folder / "figures"
    found = [(figures / f"map_{m}.png", f"{m}: the map with the true and estimated query positions")
             for m in floor.methods] + [(floor.folder / "floor.png", f"{floor.name}: the floor, a survey frame "
                                                                     "and a frame of each query set")]
    return [image(os.path.relpath(path, out), text) for path, text in found if path.exists()]


def build(run: BenchRun, floor: Floor, out: Path, preferred_crop: str | None) -> Page:
    """The floor's page."""
    crop = headline_crop(floor, preferred_crop)
    page = Page(floor_page(floor.key), f"Floor {floor.name} ({run.name})", [(str(floor.folder), run.provenance)])
    page.heading("The thesis's tables" if floor.summary else "Tables in the thesis's form")
    for table in (_thesis_tables(floor) if floor.summary else _set_tables(floor)):
        page.table(table)
    page.table(_outcome_table(floor))
    page.heading("Accuracy at fixed thresholds")
    page.table(_threshold_table(floor))
    if not metrics.has_yaw_truth(floor.trials):
        page.add(missing("% within 1° and 3°", ANGLE_WHY))
    page.plot("error-curve", charts.error_curve(metrics.error_curve(floor), floor.crops),
              "Cumulative error: % of on-map queries located within e mm",
              "Pick the crop from the menu; click a method in the legend to pick it (shift-click: several).")
    page.heading("Precision, recall, and cost")
    page.plot("precision-recall", charts.precision_recall(*metrics.pr_curve(floor, crop)),
              f"Precision against recall, crop {crop} (every answer swept by chance, then score)",
              "Dots: the method's own decision.")
    page.table(_offmap_table(floor))
    page.plot("accuracy-ms", charts.accuracy_ms(metrics.accuracy_ms(floor)),
              "Accuracy against time: a point per (method, crop), lines join each method's Pareto front")
    page.table(_cost_table(floor))
    page.heading("The estimates on the map")
    page.plot("estimates", charts.estimates(_estimate_rows(floor, crop), floor.methods),
              f"True positions (black) and each answer's best place, crop {crop}",
              "Pick the method from the menu; hover a point for the query and its answer.")
    for picture in _pictures(floor, out):
        page.add(picture)
    return page
