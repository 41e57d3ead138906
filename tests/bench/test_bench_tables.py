"""Tables from a hand-made trials frame, the thesis's numbers beside them, and `compare`."""

import json

import numpy as np
import pandas as pd

from groundmap.bench._compare import compare_runs
from groundmap.bench._tables import render_markdown, summarize, write_tables
from groundmap.bench._trials import COLUMNS, RAW_COLUMNS, with_correct
from support.bench import groundmap

CROPS = ["200x300", "60x120"]


def row(method, crop, part, split, query, located, error_mm, *, set_="queries", floor_mm=None, ms=2.0,
        verdict=None, candidate_mm=None):
    error_mm = error_mm if set_ != "offmap" else np.nan
    return {"dataset": "demo", "method": method, "set": set_, "crop": crop, "part": part, "split": split,
            "query": query, "located": located, "error_mm": error_mm,
            "floor_error_mm": floor_mm if floor_mm is not None else error_mm, "locate_ms": ms,
            "build_s": 4.0, "verdict": verdict or ("located" if located else "not_found"),
            "candidates": 1, "candidate_error_mm": error_mm if candidate_mm is None else candidate_mm,
            "chance": 0.0 if located else 1.0}


def trials_frame(good_a=(0, 1, 2, 3, 4, 5, 8), good_b=(0, 1, 2, 3, 4, 5, 6, 7, 8, 9)) -> pd.DataFrame:
    """10 queries (0–7 within, 8–9 between), 2 methods, 2 crops, parts on within, 4 off-map.

    gray9 is correct on ``good_a`` (error 2 mm), wrong elsewhere (error 50 mm);
    query 9 is not located by gray9. "mine" is correct on ``good_b``.
    """
    rows = []
    for method, good in (("gray9", good_a), ("mine", good_b)):
        for crop in CROPS:
            for q in range(10):
                split = "within" if q < 8 else "between"
                located = not (method == "gray9" and q == 9)
                rows.append(row(method, crop, "full", split, q, located, 2.0 if q in good else 50.0,
                                floor_mm=5.0 if q in good else 60.0))
        for part in ("top", "middle", "bottom"):
            for q in range(8):
                rows.append(row(method, "80x160", part, "within", q, True,
                                2.0 if (part != "middle" or q < 2) else 30.0))
        for crop in CROPS:
            for q in range(4):
                rows.append(row(method, crop, "full", "offmap", q, method == "gray9" and q == 0, np.nan,
                                set_="offmap"))
    frame = pd.DataFrame(rows)
    for column in COLUMNS:
        if column not in frame:
            frame[column] = 0.0
    return with_correct(frame[RAW_COLUMNS], 10.0)


def test_tables_give_the_planted_percentages():
    summary = summarize(trials_frame(), 10.0)
    assert summary["counts"] == {"queries": 10, "within": 8, "between": 2, "offmap": 4}
    assert summary["crops"] == CROPS and summary["parts"] == ["top", "middle", "bottom"]
    t = summary["tables"]
    assert t["5.1"]["gray9"] == {"200x300": 70.0, "60x120": 70.0}
    assert t["5.2"]["gray9"]["200x300"] == 75.0 and t["5.3"]["gray9"]["200x300"] == 50.0
    assert t["5.1"]["mine"]["60x120"] == 100.0
    assert t["5.4"]["gray9"] == {"top": 100.0, "middle": 25.0, "bottom": 100.0}
    detail = summary["details"]["gray9"]["crops"]["200x300"]
    assert detail["located_pct"] == 90.0 and detail["median_error_mm"] == 2.0
    assert detail["floor_median_error_mm"] == 5.0 and detail["locate_ms"] == 2.0
    assert summary["details"]["gray9"]["build_s"] == 4.0
    off = summary["offmap"]["gray9"]["200x300"]
    # 9 on-map + 1 off-map claims, 7 correct; 7 of 10 on-map queries found.
    assert off == {"views": 4, "false_location_pct": 25.0, "precision_pct": 70.0, "recall_pct": 70.0,
                   "copies": 0, "copies_located": 0}
    assert summary["offmap"]["mine"]["60x120"]["false_location_pct"] == 0.0


def test_markdown_shows_thesis_numbers_exactly_beside_ours():
    text = render_markdown(summarize(trials_frame(), 10.0))
    assert "| gray9 | 70.0 | <50 | 70.0 | 60.8 |" in text        # Table 5.1: thesis 200x300 <50, 60x120 60.8
    assert "## Table 5.4: parts of the 8 queries within columns" in text
    assert "| gray9 | 100.0 | 73.2 | 25.0 | 61.4 | 100.0 | 79.1 |" in text
    assert "| mine | 100.0 |  | 100.0 |  |" in text             # no thesis row for our own methods
    assert "false locations %" in text


def test_thesis_cells_follow_the_crop_not_the_column_position():
    frame = trials_frame()
    frame["crop"] = frame["crop"].replace({"60x120": "120x160"})
    text = render_markdown(summarize(frame, 10.0))
    assert "| gray9 | 70.0 | <50 | 70.0 | 66.6 |" in text       # Table 5.1, gray9, 120x160 = 66.6%


def test_summary_json_has_no_nan_and_compare_prints_differences(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir(), b.mkdir()
    write_tables(a, trials_frame(), 10.0)
    write_tables(b, trials_frame(good_a=(0, 1, 2, 3, 4, 5, 6, 7, 8)), 10.0)
    summary = json.loads((a / "summary.json").read_text())
    assert summary["thesis"]["5.3"]["i20_ratio"] == {"200x300": "77.7", "120x160": "77.7", "60x120": "63.8"}
    text = compare_runs(a, b)
    assert "| gray9 | 70.0 → 90.0 (+20.0) | 70.0 → 90.0 (+20.0) |" in text
    assert "| mine | 100.0 → 100.0 (+0.0) |" in text
    assert groundmap(["compare", str(a), str(b)]) == 0
    assert "70.0 → 90.0 (+20.0)" in capsys.readouterr().out
    assert groundmap(["compare", str(a), str(tmp_path / "missing")]) == 2


def test_an_empty_cell_is_a_dash_not_nan():
    frame = trials_frame(good_a=())
    frame = frame[frame["split"] != "between"]
    summary = summarize(frame, 10.0)
    assert summary["details"]["gray9"]["crops"]["200x300"]["median_error_mm"] is None
    assert summary["tables"]["5.3"]["mine"] == {"200x300": None, "60x120": None}
    text = render_markdown(summary)
    assert "| mine | – |  | – |  |" in text and "nan" not in text.lower()


def test_compare_reads_a_summary_written_before_outcomes_were_counted(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    old.mkdir(), new.mkdir()
    write_tables(new, trials_frame(), 10.0)
    summary = json.loads((new / "summary.json").read_text())
    for key in ("outcomes", "failures", "split_words"):
        summary.pop(key)
    for per in summary["offmap"].values():
        for cell in per.values():
            for key in ("views", "copies", "copies_located"):
                cell.pop(key)
    (old / "summary.json").write_text(json.dumps(summary))
    text = compare_runs(old, new)
    assert "| gray9 | 70.0 → 70.0 (+0.0) | 70.0 → 70.0 (+0.0) |" in text
    # search right: gray9 finds 7 of 10 best places; the old run has no such cell
    assert "## Search right (% of on-map queries)" in text and "| gray9 | – → 70.0 | – → 70.0 |" in text
