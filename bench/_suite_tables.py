"""The suite's reports in words: the leaderboard, and per floor the tables of Table 5.1's form.

Everything is computed from the trial rows (``<floor>/trials.csv``), as
:mod:`bench._tables` does for one dataset, and uses its definitions:
correct = located within the tolerance of the map-relative truth; the
false-location rate = share of a floor's off-map queries located, copies
left out (:mod:`bench._copies`); precision = correct / all located (on- and
off-map); recall = correct / on-map queries; search and decision apart as
:mod:`bench._outcomes` counts them. A (method, floor) whose map or locates
failed, or whose method cannot map the floor's survey, is shown as "—" with
the reason beneath the table.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..datasets._atomic import atomic_path
from ..methods._registry import DEFAULT_METHOD
from ._fair_recall import fair_recall, fair_recall_table
from ._matrix import HARD_SET, OFFMAP_SET, QUERIES
from ._outcomes import OUTCOME_HEADERS, OUTCOMES, offmap_outcomes, outcomes, precision
from ._tables import MISSING, error_notes, fmt, markdown_table, trial_errors

ON_MAP_SETS = {QUERIES: "normal", HARD_SET: "hard"}


def _pct(flags: pd.Series) -> float | None:
    return None if len(flags) == 0 else round(100.0 * float(flags.mean()), 2)


def cell_metrics(trials: pd.DataFrame, method: str, crop: str) -> dict:
    """% correct of each on-map set, and the off-map false-location rate (copies left out), of one
    method and crop."""
    rows = trials[(trials["method"] == method) & (trials["crop"] == crop)]
    out = {name: _pct(rows.loc[rows["set"] == key, "correct"]) for key, name in ON_MAP_SETS.items()}
    out["false_location"] = offmap_outcomes(rows[rows["set"] == OFFMAP_SET])["false_location_pct"]
    return out


def leaderboard(floors: dict[str, pd.DataFrame], methods: list[str], crop: str) -> dict:
    """``{method: {"floor/set": {"correct": %, "false_location": %}}}`` at ``crop`` (None: failed)."""
    board = {}
    for method in methods:
        row = {}
        for floor, trials in floors.items():
            cells = cell_metrics(trials, method, crop)
            for name in ON_MAP_SETS.values():
                row[f"{floor}/{name}"] = (None if cells[name] is None else
                                          {"correct": cells[name], "false_location": cells["false_location"]})
        board[method] = row
    return board


def decisions(floors: dict[str, pd.DataFrame], methods: list[str], crop: str, failures: dict) -> dict:
    """``{method: {floor: outcomes}}`` at ``crop``: search and decision over the floor's normal and hard
    queries (:func:`bench._outcomes.outcomes`), with the off-map false-location rate and copies; None
    where the method failed."""
    board = {}
    for method in methods:
        row = {}
        for floor, trials in floors.items():
            rows = trials[(trials["method"] == method) & (trials["crop"] == crop)]
            on, off = rows[rows["set"] != OFFMAP_SET], rows[rows["set"] == OFFMAP_SET]
            row[floor] = (None if (floor, method) in failures or not len(on)
                          else {**outcomes(on), "offmap": offmap_outcomes(off)})
        board[method] = row
    return board


def render_decisions(board: dict, crop: str) -> list[str]:
    """The leaderboard's second table: per method and floor, search and decision apart."""
    header = ["method", "floor", *(OUTCOME_HEADERS[k] for k in OUTCOMES), "off-map located %", "copies"]
    rows = []
    for method, row in board.items():
        for floor, cell in row.items():
            if cell is None:
                rows.append([method, floor, *[MISSING] * (len(OUTCOMES) + 2)])
                continue
            off = cell["offmap"]
            rows.append([method, floor, *(fmt(cell[k]) for k in OUTCOMES), fmt(off["false_location_pct"]),
                         f"{off['copies']} ({off['copies_located']} located)" if off["copies"] else "0"])
    return [f"## Search and decision apart: normal + hard queries, crop {crop}", "",
            "Search right: the best place lies within the tolerance whatever the verdict. Located right, false "
            "(located, wrong) and declined add up to 100; ambiguous, truth among: declined as ambiguous with "
            "the truth among the candidates. Off-map located: % of the off-map views located, copies (views "
            "whose texture the map also holds) left out and counted beside.", "",
            *markdown_table(header, rows)]


def extremes(board: dict) -> dict:
    """Each method's best and worst leaderboard cell (by % correct)."""
    out = {}
    for method, row in board.items():
        cells = [(key, cell["correct"]) for key, cell in row.items() if cell is not None]
        if cells:
            best, worst = max(cells, key=lambda c: c[1]), min(cells, key=lambda c: c[1])
            out[method] = {"best": {"cell": best[0], "correct": best[1]},
                           "worst": {"cell": worst[0], "correct": worst[1]}}
    return out


def _notes(failures: dict[tuple[str, str], str]) -> list[str]:
    if not failures:
        return []
    lines = ["Failed groups (their cells are " + MISSING + "):", ""]
    lines += [f"- `{method}` on `{floor}`: {reason}" for (floor, method), reason in sorted(failures.items())]
    return lines + [""]


def render_leaderboard(board: dict, floors: list[str], crop: str, tolerance_mm: float, counts: dict,
                       failures: dict, extra: list[str] = ()) -> str:
    """``leaderboard.md``: methods × (floor, set), the best cell of each column in bold; then the
    lines of ``extra`` (search and decision, the fair comparison)."""
    columns = [f"{floor}/{name}" for floor in floors for name in ON_MAP_SETS.values()]
    best = {}
    for column in columns:
        values = [row[column]["correct"] for row in board.values() if row.get(column)]
        best[column] = max(values) if values else None
    rows = []
    for method, row in board.items():
        cells = [method]
        for column in columns:
            cell = row.get(column)
            if cell is None:
                cells.append(MISSING)
                continue
            text = fmt(cell["correct"])
            if cell["correct"] == best[column]:
                text = f"**{text}**"
            cells.append(f"{text} ({fmt(cell['false_location'])})")
        rows.append(cells)
    count_text = "; ".join(f"{floor}: {c['normal']} normal, {c['hard']} hard, {c['offmap']} off-map"
                           for floor, c in counts.items())
    lines = ["# Benchmark suite: leaderboard", "",
             f"Cells: % of the queries located within {tolerance_mm:g} mm of the map-relative truth, "
             f"crop {crop}; in brackets the floor's false-location rate (% of its off-map queries the "
             "method located). The best cell of each column is bold. Floors and query sets: "
             "docs/synthetic-data.md; how this is run and read: docs/benchmark.md (\"The suite\"). "
             "Per floor tables: `<floor>/tables.md`; plots: `precision_recall.png`, `accuracy_vs_ms.png`.",
             "", f"Queries per floor: {count_text}.", ""]
    lines += markdown_table(["method", *columns], rows)
    return "\n".join(lines + list(extra) + _notes(failures))


def _set_table(trials: pd.DataFrame, methods: list[str], crops: list[str], key: str, failed: set) -> list[str]:
    """Table 5.1's form for one set (methods × crops, % correct), then its errors and cost."""
    rows, cost = [], []
    for method in methods:
        if method in failed:
            rows.append([method, *[MISSING] * len(crops)])
            continue
        mine = trials[(trials["method"] == method) & (trials["set"] == key)]
        rows.append([method, *[fmt(_pct(mine.loc[mine["crop"] == c, "correct"])) for c in crops]])
        for crop in crops:
            cell = mine[mine["crop"] == crop]
            good = cell.loc[cell["correct"], "error_mm"].dropna()
            cost.append([method, crop, fmt(_pct(cell["located"])), fmt(_pct(cell["correct"])),
                         fmt(good.median() if len(good) else None, 2),
                         fmt(good.quantile(0.95) if len(good) else None, 2),
                         fmt(cell["locate_ms"].median() if len(cell) else None),
                         fmt(mine["build_s"].median() if len(mine) else None)])
    n = trials.loc[trials["set"] == key, "query"].nunique()
    decided = [[m, c, *(fmt(d[k]) for k in OUTCOMES)] for m in methods if m not in failed for c in crops
               for d in [outcomes(trials[(trials["method"] == m) & (trials["set"] == key) & (trials["crop"] == c)])]]
    return ([f"## {ON_MAP_SETS[key]}: all {n} queries (the form of Table 5.1)", "",
             *markdown_table(["method", *crops], rows),
             f"### {ON_MAP_SETS[key]}: search and decision apart", "",
             *markdown_table(["method", "crop", *(OUTCOME_HEADERS[k] for k in OUTCOMES)], decided),
             f"### {ON_MAP_SETS[key]}: errors of correct locations and cost", "",
             *markdown_table(["method", "crop", "located %", "correct %", "median mm", "p95 mm", "ms/locate",
                              "build s"], cost)])


def _offmap_table(trials: pd.DataFrame, methods: list[str], crops: list[str], failed: set) -> list[str]:
    rows = []
    for method in methods:
        if method in failed:
            continue
        mine = trials[trials["method"] == method]
        for crop in crops:
            cell = mine[mine["crop"] == crop]
            on, off = cell[cell["set"] != OFFMAP_SET], cell[cell["set"] == OFFMAP_SET]
            away = offmap_outcomes(off)
            rows.append([method, crop, fmt(away["false_location_pct"]), fmt(precision(on, off)),
                         fmt(_pct(on["correct"])), str(away["copies"]), str(away["copies_located"])])
    n = trials.loc[trials["set"] == OFFMAP_SET, "query"].nunique()
    return [f"## Off-map queries ({n}): false locations, and precision and recall over both on-map sets", "",
            "Copies (views whose texture the map also holds) are left out of the false locations and the "
            "precision and counted beside.", "",
            *markdown_table(["method", "crop", "false locations %", "precision %", "recall %", "copies",
                             "copies located"], rows)]


def render_floor_tables(floor: str, trials: pd.DataFrame, methods: list[str], crops: list[str],
                        tolerance_mm: float, failures: dict) -> str:
    """``<floor>/tables.md``: each on-map set in the form of Table 5.1 with errors and cost, then off-map."""
    failed = {m for (f, m) in failures if f == floor}
    lines = [f"# Benchmark suite: floor `{floor}`", "",
             f"Cells are % correct: located within {tolerance_mm:g} mm of the map-relative truth. The "
             "picture `floor.png` shows the floor, a survey frame and a frame of each query set. "
             "Definitions: docs/benchmark.md.", ""]
    for key in ON_MAP_SETS:
        lines += _set_table(trials, methods, crops, key, failed)
    lines += _offmap_table(trials, methods, crops, failed)
    return "\n".join(lines + _notes({k: v for k, v in failures.items() if k[0] == floor})
                     + error_notes(trial_errors(trials)))


def set_counts(trials: pd.DataFrame) -> dict:
    """Number of distinct queries of each set (by the suite's names)."""
    names = {**ON_MAP_SETS, OFFMAP_SET: "offmap"}
    return {names[key]: int(trials.loc[trials["set"] == key, "query"].nunique()) for key in names}


def write_suite_tables(out: Path, floors: dict[str, pd.DataFrame], methods: list[str], crops: list[str],
                       crop: str, tolerance_mm: float, failures: dict, provenance: dict | None = None) -> dict:
    """Write ``leaderboard.md``, ``summary.json`` and every ``<floor>/tables.md``; return the summary
    (with ``provenance``, :func:`bench._provenance.provenance`, when given)."""
    board = leaderboard(floors, methods, crop)
    for (floor, method) in failures:
        for name in ON_MAP_SETS.values():
            board[method][f"{floor}/{name}"] = None
    counts = {floor: set_counts(trials) for floor, trials in floors.items()}
    for floor, trials in floors.items():
        with atomic_path(out / floor / "tables.md") as tmp:
            tmp.write_text(render_floor_tables(floor, trials, methods, crops, tolerance_mm, failures))
    decided = decisions(floors, methods, crop, failures)
    fair = fair_recall(floors, methods, crop, DEFAULT_METHOD)
    errors = {floor: per for floor, trials in floors.items() if (per := trial_errors(trials))}
    extra = render_decisions(decided, crop) + fair_recall_table(fair, DEFAULT_METHOD, crop) + error_notes(errors)
    with atomic_path(out / "leaderboard.md") as tmp:
        tmp.write_text(render_leaderboard(board, list(floors), crop, tolerance_mm, counts, failures, extra))
    summary = {"crop": crop, "tolerance_mm": tolerance_mm, "methods": methods, "floors": list(floors),
               "counts": counts, "leaderboard": board, "decisions": decided, "fair_recall": fair,
               "extremes": extremes(board),
               "trial_errors": errors,
               "failures": [{"floor": f, "method": m, "reason": r} for (f, m), r in sorted(failures.items())]}
    if provenance is not None:
        summary["provenance"] = provenance
    with atomic_path(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    return summary
