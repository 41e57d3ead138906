"""A method's page: its configuration as each run recorded it, every floor, and its cost.

The configuration (the registered method or preset and every option) is the
run's own record (``provenance.config.methods``); a run that did not record
it says so. Build time by stage and the map's size in memory are the run's
``maps.csv`` (:mod:`bench._map_costs`); locate time the median and 95th
percentile of one locate call, and the medians of its search and its located decision
(``decide_ms`` of the trials).
"""

from __future__ import annotations

import pandas as pd

from . import _charts as charts
from . import _metrics as metrics
from ._floor_page import headline_crop
from ._html import missing
from ._pages import Page, floor_page, method_page
from ._runs import BenchRun
from ._tables import Cell, Table

#: The columns of ``maps.csv`` the stage table shows, with their headings.
STAGES = {"mosaic_s": "mosaic s (features, registration, composition)",
          "build_s": "whole build s",
          "map_mb": "map in memory MB"}


def _config_table(run: BenchRun, label: str) -> Table | None:
    config = ((run.provenance or {}).get("config") or {}).get("methods", {}).get(label)
    if not config:
        return None
    rows = [["method or preset", config["method"]]] + [[k, str(v)] for k, v in config["options"].items()]
    return Table(f"config-{run.name}", f"Configuration in {run.name}", ["option", "value"], rows)


def _floor_rows(run: BenchRun, label: str) -> tuple[list, list[dict]]:
    rows, bars = [], []
    for floor in run.floors:
        if label not in floor.methods:
            continue
        href = floor_page(floor.key)
        for c in floor.crops:
            d = metrics.cell_outcomes(floor.cell(label, c))
            if d is None:
                continue
            cost = metrics.cost(floor.cell(label, c))
            rows.append([run.name, Cell(floor.name, href), c, d["queries"], d["search_right"], d["located_right"],
                         d["false"], d["declined"], cost["build_s"], cost["locate_ms_median"], cost["locate_ms_p95"],
                         cost["search_ms_median"], cost["decide_ms_median"]])
            bars.append({"floor": floor.key, "crop": c, "correct": d["located_right"], "href": href})
    return rows, bars


def _stage_rows(run: BenchRun, label: str) -> list[list] | None:
    """Each floor's map of ``label``: build seconds by stage and MB in memory; None when the run has
    no ``maps.csv``."""
    rows, recorded = [], False
    for floor in run.floors:
        maps = floor.maps
        if maps is None or label not in floor.methods:
            continue
        recorded = True
        for r in maps[maps["method"] == label].to_dict("records"):
            rows.append([run.name, Cell(floor.name, floor_page(floor.key)),
                         *(None if pd.isna(r[k]) else r[k] for k in STAGES)])
    return rows if recorded else None



def build(benches: list[BenchRun], label: str, preferred_crop: str | None) -> Page:
    """The page of the method (row label) ``label`` over every run that has it."""
    mine = [r for r in benches if any(label in f.methods for f in r.floors)]
    page = Page(method_page(label), f"Method {label}", [(str(r.folder), r.provenance) for r in mine])
    page.heading("Configuration")
    for run in mine:
        table = _config_table(run, label)
        if table is None:
            page.add(missing(f"configuration in {run.name}", "this run's summary.json has no provenance; runs "
                                                               "of groundmap bench record it"))
        else:
            page.table(table)
    table = Table("floors", "Every floor: search and decision, and cost",
                  ["run", "floor", "crop", "queries", "search right %", "located right %", "false %", "declined %",
                   "build s", "ms/locate median", "ms/locate p95", "search ms median", "decision ms median"],
                  note="On-map queries, full crops. build s: the whole map build (its stages below); ms/locate: "
                       "one locate call, split into its search and its located decision (the evidence read off "
                       "the search's surface, rivals re-read, the located rule; a dash for a run that did not "
                       "time them). Timings are from whatever else the machine was doing then.")
    bars = []
    for run in mine:
        rows, more = _floor_rows(run, label)
        table.rows += rows
        bars += more
    page.heading("Every floor")
    page.table(table)
    if bars:
        page.plot("floors", charts.method_floors(bars), f"{label}: located right % on every floor and crop")
    page.heading("Build stages and memory")
    stages = Table("stages", "The map's build time by stage, and its size in memory",
                   ["run", "floor", *STAGES.values()],
                   note="From the map's own record (the run's maps.csv). A stage the method does not have is a "
                        "dash. In memory: the feature and gray mosaics and the map's extra arrays. A locate's "
                        "stages, search and decision, are in the table above.")
    for run in mine:
        rows = _stage_rows(run, label)
        if rows is None:
            page.add(missing(f"build stages and memory in {run.name}", "this run has no maps.csv; runs of "
                                                                       "groundmap bench write it"))
        else:
            stages.rows += rows
    if stages.rows:
        page.table(stages)
    crops = {headline_crop(f, preferred_crop) for r in mine for f in r.floors}
    page.add(f'<p class="note">The index shows this method at crop {", ".join(sorted(crops))}.</p>')
    return page
