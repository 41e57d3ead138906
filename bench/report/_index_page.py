"""The index: floors × methods (located right / false / declined), the search-and-decision split,
the fair-recall comparison, the tracked drives, and a link to every page.

A cell's numbers are the run's own: a suite's ``decisions`` (normal + hard
queries at its leaderboard crop), a bench run's ``outcomes`` at the same
crop when it has it (else its first crop).
"""

from __future__ import annotations

from .._outcomes import OUTCOME_HEADERS, OUTCOMES
from . import _charts as charts
from . import _metrics as metrics
from ._floor_page import headline_crop
from ._html import esc
from ._pages import Page, floor_page, method_page, tracking_page
from ._runs import BenchRun, Floor, TrackingRun
from ._tables import Cell, Table


def cell_outcomes(run: BenchRun, floor: Floor, crop: str) -> dict[str, dict | None]:
    """``{method: outcomes or None}`` of one floor as its run's summary holds them."""
    if run.kind == "suite":
        return {m: run.summary["decisions"].get(m, {}).get(floor.name) for m in floor.methods}
    return {m: floor.summary.get("outcomes", {}).get(m, {}).get(crop) for m in floor.methods}


def _grid(runs: list[BenchRun], methods: list[str], crop: str | None) -> tuple[Table, list[dict], Table]:
    """The floors × methods table, its heatmap's rows, and the long search-and-decision table."""
    grid = Table("floors-methods", "Floors × methods: located right / false / declined %", ["run", "floor", "crop",
                 *methods], note="Each cell: located right / false / declined, % of the floor's on-map queries "
                 "(a suite: normal + hard). Sorting a method's column sorts by located right. A cell opens the "
                 "floor's page.")
    split = Table("search-decision", "Search and decision apart, per floor and method",
                  ["run", "floor", "crop", "method", *(OUTCOME_HEADERS[k] for k in OUTCOMES), "queries"],
                  note="Search right: the best place within the tolerance whatever the verdict; the method's "
                       "decision then locates it (located right) or declines it.")
    heat = []
    for run in runs:
        for floor in run.floors:
            at = run.summary["crop"] if run.kind == "suite" else headline_crop(floor, crop)
            cells = cell_outcomes(run, floor, at)
            href = floor_page(floor.key)
            row = [run.name, Cell(floor.name, href), at]
            for m in methods:
                d = cells.get(m)
                row.append(Cell(None if d is None else f"{d['located_right']} / {d['false']} / {d['declined']}",
                                f"{href}#decisions", None if d is None else d["located_right"]))
                if d:
                    split.rows.append([run.name, Cell(floor.name, href), at, Cell(m, method_page(m)),
                                       *(d[k] for k in OUTCOMES), d["queries"]])
                    heat.append({"floor": floor.key, "method": m, "crop": at, "located_right": d["located_right"],
                                 "false": d["false"], "declined": d["declined"], "href": href})
            grid.rows.append(row)
    return grid, heat, split


def _fair_table(run: BenchRun) -> Table | None:
    fair = run.summary.get("fair_recall") or {}
    if not fair:
        return None
    rivals = list(dict.fromkeys(m for c in fair.values() for m in c["rivals"]))
    rows = [[Cell(f, floor_page(f"{run.name}-{f}")), c["false_pct"], c["recall_pct"],
             *(c["rivals"].get(m) for m in rivals)] for f, c in fair.items()]
    return Table(f"fair-recall-{run.name}", f"{run.name}: recall at the default's own false rate, crop "
                 f"{run.summary['crop']}", ["floor", "default false %", "default recall %",
                                            *(f"{m} recall %" for m in rivals)], rows,
                 "Each thesis method keeps the answers whose score reaches the lowest threshold that makes no "
                 "larger share of false answers than the default's (chosen on the test set itself).")


def _tracking_table(runs: list[TrackingRun]) -> Table:
    rows = [[run.name, Cell(r["floor"], tracking_page(run.name, r["floor"])), r["method"], r["frames"],
             r["within_10mm_pct"], r["confident_errors"], r["frames_to_recover"], r["frames_per_s"],
             r["tracker_ms_p99"]] for run in runs for r in run.data["rows"]]
    return Table("tracking", "Tracked drives", ["run", "floor", "method", "frames", "within 10 mm %",
                                                "confident errors", "frames to recover after the kidnap",
                                                "frames/s", "ms p99"], rows,
                 "frames/s and ms are valid only from a run on an otherwise idle machine.")


def _links(names: list[tuple[str, str]]) -> str:
    return '<ul class="pages">' + "".join(f'<li><a href="{esc(h)}">{esc(t)}</a></li>' for t, h in names) + "</ul>"


def build(benches: list[BenchRun], trackings: list[TrackingRun], methods: list[str]) -> Page:
    """The index page."""
    suites = [r for r in benches if r.kind == "suite"]
    crop = suites[0].summary["crop"] if suites else None
    page = Page("index.html", "groundmap results", [(str(r.folder), r.provenance) for r in [*benches, *trackings]])
    if benches:
        grid, heat, split = _grid(benches, methods, crop)
        page.heading("Floors and methods")
        page.table(grid)
        page.plot("floors-methods", charts.heatmap(heat), "Located right % (click a cell for its floor)")
        page.table(split)
        curves = [dict(row, floor=floor.key) for run in benches for floor in run.floors
                  for row in metrics.error_curve(floor, [headline_crop(floor, crop)])]
        page.plot("error-curves", charts.error_curve(curves, [f.key for r in benches for f in r.floors], "floor"),
                  "Cumulative error on each floor: % of on-map queries located within e mm",
                  "Pick the floor from the menu (each at the crop of the table above); click a method in the "
                  "legend to pick it (shift-click: several).")
        for run in suites:
            fair = _fair_table(run)
            if fair:
                page.heading("The fair-recall comparison")
                page.table(fair)
    if trackings:
        page.heading("Tracking")
        page.table(_tracking_table(trackings))
    page.heading("Every page")
    page.add(_links([(f"floor {f.name} ({r.name})", floor_page(f.key)) for r in benches for f in r.floors]
                    + [(f"method {m}", method_page(m)) for m in methods]
                    + [(f"drive {row['floor']} ({r.name})", tracking_page(r.name, row["floor"]))
                       for r in trackings for row in r.data["rows"]]))
    return page
