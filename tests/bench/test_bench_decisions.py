"""Search and decision apart: planted trials with known truth give the counted outcomes, the
precision–recall sweep and the fair comparison; a grid-only method on a free path is a dash."""

import json

import numpy as np
import pandas as pd
import pytest

from groundmap.bench._fair_recall import fair_recall, own_decision, recall_at_false_rate
from groundmap.bench._suite_plots import precision_recall
from groundmap.bench._suite_tables import decisions
from groundmap.bench._tables import render_markdown, summarize
from groundmap.bench._trials import COLUMNS, RAW_COLUMNS, read_table, with_correct
from support.bench import dataset_args, groundmap, make_dataset, use_plugin

TOL = 10.0


def planted(method="mine", rows=None) -> pd.DataFrame:
    """Raw rows ``(set, query, verdict, error_mm, candidate_error_mm, score, chance)`` → judged trials."""
    rows = rows or [
        ("queries", 0, "located", 2.0, 2.0, 0.9, 0.0),       # located right
        ("queries", 1, "not_found", 3.0, 3.0, 0.4, 0.5),     # declined, best place right
        ("queries", 2, "ambiguous", 80.0, 1.0, 0.8, 0.3),    # ambiguous, truth a runner-up
        ("queries", 3, "located", 50.0, 50.0, 0.7, 0.01),    # false
        ("queries", 4, "not_found", 90.0, 90.0, 0.2, 0.9),   # declined, wrong
        ("offmap", 0, "located", np.nan, np.nan, 0.95, 0.0),  # a copy: located where its texture is
        ("offmap", 1, "located", np.nan, np.nan, 0.6, 0.02),  # a false location
        ("offmap", 2, "not_found", np.nan, np.nan, 0.1, 1.0),
    ]
    frame = pd.DataFrame([{
        "dataset": "demo", "method": method, "set": s, "crop": "120x160", "part": "full",
        "split": "offmap" if s == "offmap" else "within", "query": q, "verdict": v, "located": v == "located",
        "error_mm": e, "floor_error_mm": e, "candidate_error_mm": c, "candidates": 2 if v == "ambiguous" else 1,
        "score": sc, "chance": ch, "confidence": 0.0, "locate_ms": 1.0, "build_s": 1.0}
        for s, q, v, e, c, sc, ch in rows])
    for column in RAW_COLUMNS:
        if column not in frame:
            frame[column] = 0.0
    copies = pd.DataFrame({"set": ["offmap"] * 3, "query": [0, 1, 2], "crop": ["120x160"] * 3,
                           "copy": [True, False, False], "copy_ncc": [0.97, 0.2, 0.1]})
    return with_correct(frame[RAW_COLUMNS], TOL, copies)


def test_planted_outcomes_are_counted_apart():
    trials = planted()
    assert list(trials.columns) == COLUMNS
    assert trials["search_right"].tolist()[:5] == [True, True, False, False, False]
    assert trials["correct"].tolist()[:5] == [True, False, False, False, False]
    assert trials["truth_in_candidates"].tolist()[:5] == [True, True, True, False, False]
    summary = summarize(trials, TOL)
    got = summary["outcomes"]["mine"]["120x160"]
    assert got == {"queries": 5, "search_right": 40.0, "located_right": 20.0, "ambiguous_truth": 20.0,
                   "false": 20.0, "declined": 60.0, "declined_right": 20.0}
    off = summary["offmap"]["mine"]["120x160"]
    # the copy is neither a false location nor in the precision: 1 of 2 other views located
    assert off["views"] == 2 and off["false_location_pct"] == 50.0
    assert off["copies"] == 1 and off["copies_located"] == 1
    assert off["precision_pct"] == pytest.approx(100 / 3, abs=0.01)     # 1 correct of 2 + 1 located
    assert summary["tables"]["5.1"]["mine"]["120x160"] == 20.0        # the thesis's measure unchanged
    text = render_markdown(summary)
    assert "Search and decision" in text and "| mine | 120x160 | 40.0 | 20.0 | 20.0 | 20.0 | 60.0 | 20.0 |" in text
    board = decisions({"demo": trials}, ["mine"], "120x160", {})
    assert board["mine"]["demo"]["ambiguous_truth"] == 20.0 and board["mine"]["demo"]["offmap"]["copies"] == 1


def test_precision_recall_sweeps_every_answer_by_chance_then_score():
    recall, precision, point = precision_recall(planted())
    # order by chance: q0 (0, right), q3 (0.01), off1 (0.02), q2 (0.3), q1 (0.5, right), q4, off2; copy left out
    assert np.allclose(recall, [0.2, 0.2, 0.2, 0.2, 0.4, 0.4, 0.4])
    assert np.allclose(precision, [1, 1 / 2, 1 / 3, 1 / 4, 2 / 5, 2 / 6, 2 / 7])
    assert point == pytest.approx((0.2, 1 / 3))      # its own decision: q0 right of q0, q3, off1 located


def test_fair_recall_gives_a_thesis_method_its_best_threshold_per_floor():
    default = planted("i20_ratio_global")
    # i20_ratio keeps answers by score: right best places at scores 0.9, 0.8, 0.4; wrong ones at 0.85, 0.3
    thesis = planted("i20_ratio", [
        ("queries", 0, "located", 1.0, 1.0, 0.9, 0.0), ("queries", 1, "located", 60.0, 60.0, 0.85, 0.0),
        ("queries", 2, "located", 1.0, 1.0, 0.8, 0.0), ("queries", 3, "located", 1.0, 1.0, 0.4, 0.0),
        ("queries", 4, "located", 70.0, 70.0, 0.3, 0.0), ("offmap", 0, "located", np.nan, np.nan, 0.99, 0.0),
        ("offmap", 1, "located", np.nan, np.nan, 0.35, 0.0), ("offmap", 2, "located", np.nan, np.nan, 0.2, 0.0)])
    false_pct, recall = own_decision(default)
    assert false_pct == pytest.approx(100 * 2 / 7) and recall == pytest.approx(20.0)   # q3 and off1 of 7 answers
    # two false answers allowed: keep down to 0.4 (wrong: q1 and off1 at 0.35 is below) → 3 right of 5
    assert recall_at_false_rate(thesis, false_pct) == pytest.approx(60.0)
    assert recall_at_false_rate(thesis, 0.0) == pytest.approx(20.0)                   # only q0 above q1
    both = pd.concat([default, thesis], ignore_index=True)
    got = fair_recall({"demo": both}, ["i20_ratio_global", "i20_ratio", "phase_corr"], "120x160",
                      "i20_ratio_global")
    assert got["demo"]["rivals"] == {"i20_ratio": 60.0} and got["demo"]["recall_pct"] == 20.0


def test_an_old_trials_file_loads_with_verdicts_from_located(tmp_path):
    old_columns = [c for c in COLUMNS if c not in ("chance", "verdict", "candidates", "candidate_error_mm",
                                                   "search_right", "truth_in_candidates", "copy", "copy_ncc")]
    old = planted()[old_columns].copy()
    old.loc[~old["located"], ["est_x_px", "error_mm"]] = np.nan       # old files dropped unlocated estimates
    path = tmp_path / "trials.csv"
    old.to_csv(path, index=False)
    table = read_table(path)
    assert list(table.columns) == COLUMNS
    assert table["verdict"].tolist()[:5] == ["located", "not_found", "not_found", "located", "not_found"]
    assert (table["search_right"] == table["correct"]).all()
    assert summarize(table, TOL)["outcomes"]["mine"]["120x160"]["located_right"] == 20.0


def test_a_grid_only_method_on_a_free_path_is_a_dash_with_its_reason(tmp_path, monkeypatch, capsys):
    use_plugin(monkeypatch, tmp_path)
    paths = make_dataset(tmp_path / "data", free_path=True)
    out = tmp_path / "out"
    argv = ["bench", *dataset_args(paths), "--methods", "example_mean,gray9", "--crops", "24x32",
            "--parts", "full", "--tolerance-mm", "3", "--workers", "1", "--out", str(out), "--quiet",
            "--no-figures"]
    assert groundmap(argv) == 0
    assert "gray9 cannot map data: the survey is a free path" in capsys.readouterr().err
    tables = (out / "tables.md").read_text()
    assert "| gray9 | — |" in tables and "- `gray9`: the survey is a free path" in tables
    assert "queries on a lane" in tables and "between lanes" in tables and "within columns" not in tables
    summary = json.loads((out / "summary.json").read_text())
    assert "free path" in summary["failures"]["gray9"]
    assert set(pd.read_csv(out / "trials.csv")["method"]) == {"example_mean"}


def test_an_offmap_view_cloned_from_the_map_is_counted_as_a_copy(tmp_path, monkeypatch):
    from groundmap.bench import _runner as runner
    from groundmap.bench._copies import TruthFloor
    from support.bench import MM_PER_PX, texture

    use_plugin(monkeypatch, tmp_path)
    truth = TruthFloor(texture(clone_offmap=True), MM_PER_PX, 0.0, 0.0)     # gray, pixel (x, y) at (x, y)·s
    monkeypatch.setattr(runner, "truth_floor", lambda spec: truth)
    paths = make_dataset(tmp_path / "data", clone_offmap=True)
    out = tmp_path / "out"
    argv = ["bench", *dataset_args(paths), "--methods", "example_mean", "--crops", "48x64,24x32",
            "--parts", "full", "--tolerance-mm", "3", "--workers", "1", "--out", str(out), "--quiet",
            "--no-figures"]
    assert groundmap(argv) == 0
    trials = pd.read_csv(out / "trials.csv")
    off = trials[trials["set"] == "offmap"]
    assert off.loc[off["query"] == 0, "copy"].all() and not off.loc[off["query"] != 0, "copy"].any()
    assert off.loc[off["query"] == 0, "located"].all()          # the method finds the copy's place
    summary = json.loads((out / "summary.json").read_text())
    cell = summary["offmap"]["example_mean"]["48x64"]
    assert cell["copies"] == 1 and cell["copies_located"] == 1 and cell["views"] == 2
    assert (out / "groups" / "copies.csv").exists()
    assert groundmap(argv) == 0                                  # kept from the cache on a rerun
