"""``groundmap report``: the site's pages, and every number on them equal to the run's CSV or JSON."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from groundmap.bench._matrix import load_matrix, with_overrides
from groundmap.bench._provenance import provenance
from groundmap.bench.report._site import build_site
from groundmap.bench.report._tables import latex_escape
from groundmap.cli._main import main
from support.report import RESULTS, as_dicts, page_tables, shown, small_run

SITE = RESULTS / "site"


@pytest.fixture(scope="module")
def planted(tmp_path_factory):
    """A small run whose gray9 errors are planted: a third at 0.5 mm, a third at 3 mm, a third at 7 mm,
    all located, their headings off by 0.5°, 2° and 5° in turn (a wrap past 180° among them); then its site."""
    root = tmp_path_factory.mktemp("report")
    matrix = with_overrides(load_matrix(None), methods=["gray9", "i20_ratio"])
    trials = small_run(root / "run", provenance=provenance(matrix))
    gray = (trials["method"] == "gray9") & (trials["set"] != "offmap")
    planted = np.resize([0.5, 3.0, 7.0], int(gray.sum()))
    trials.loc[gray, "error_mm"] = planted
    trials.loc[gray, ["located", "search_right", "correct"]] = True
    turned = np.resize(np.radians([0.5, -2.0, 5.0]), int(gray.sum()))
    trials["true_yaw"] = np.where(trials["set"] != "offmap", 0.0, np.nan)
    trials.loc[gray, "true_yaw"] = np.resize([3.14, 0.2, -1.0], int(gray.sum()))
    trials.loc[gray, "est_yaw"] = np.angle(np.exp(1j * (trials.loc[gray, "true_yaw"] + turned)))
    trials["decide_ms"] = 0.25 * trials["locate_ms"]          # a planted quarter of each locate decides
    trials.to_csv(root / "run" / "trials.csv", index=False)
    build_site([root / "run"], root / "site")
    return root, trials


def test_the_threshold_table_recovers_planted_errors(planted):
    root, trials = planted
    rows = as_dicts(page_tables(root / "site" / "floor-run-default.html")["thresholds"])
    gray = [r for r in rows if r["method"] == "gray9"]
    assert {r["crop"] for r in gray} == {"200x300", "120x160", "60x120"}
    for row in gray:
        errors = trials.loc[(trials["method"] == "gray9") & (trials["set"] != "offmap") & (trials["part"] == "full")
                            & (trials["crop"] == row["crop"]), "error_mm"].to_numpy()
        for mm in (1, 5, 10):
            assert float(row[f"within {mm} mm %"]) == pytest.approx(100 * np.mean(errors <= mm), abs=0.005)
        assert float(row["within 1 mm %"]) == pytest.approx(100 / 3, abs=1)   # the planted thirds
        assert float(row["within 5 mm %"]) == pytest.approx(200 / 3, abs=1)
        assert row["within 10 mm %"] == "100.0"
        assert float(row["within 10 mm and 1° %"]) == pytest.approx(100 / 3, abs=1)
        assert float(row["within 10 mm and 3° %"]) == pytest.approx(200 / 3, abs=1)
    i20 = [r for r in rows if r["method"] == "i20_ratio"]
    assert i20
    for row in i20:   # its headings are right (0), so the pose counts wherever the place is within 10 mm
        assert row["within 10 mm and 3° %"] == row["within 10 mm %"]
    page = (root / "site" / "floor-run-default.html").read_text()
    assert "within 1° and 3°" not in page            # recorded, so no 'not recorded' note
    index = json.loads((root / "site" / "data" / "index.json").read_text())["plots"]["error-curves"]["curve"]
    at = {(r["method"], r["mm"]): r["pct"] for r in index if r["floor"] == "run-default"}
    headline = next(r for r in gray if r["crop"] == "200x300")        # the index shows a bench at its first crop
    assert at[("gray9", 1.0)] == float(headline["within 1 mm %"]) and at[("gray9", 10.0)] == 100.0


def test_the_method_page_splits_each_locate_into_its_search_and_its_decision(planted):
    root, trials = planted
    rows = as_dicts(page_tables(root / "site" / "method-gray9.html")["floors"])
    assert rows, "the method page has no floors rows"
    on = trials[(trials["method"] == "gray9") & (trials["set"] != "offmap") & (trials["part"] == "full")]
    for row in rows:
        cell = on[on["crop"] == row["crop"]]
        assert float(row["decision ms median"]) == pytest.approx(0.25 * cell["locate_ms"].median(), abs=1e-3)
        assert float(row["search ms median"]) == pytest.approx(0.75 * cell["locate_ms"].median(), abs=1e-3)


def test_every_page_kind_is_written_with_its_tables_as_csv_and_latex(planted):
    root, _ = planted
    site = root / "site"
    for name in ("index.html", "floor-run-default.html", "method-gray9.html", "method-i20_ratio.html",
                 "assets/vega-bundle.js", "assets/site.css", "data/index.json"):
        assert (site / name).exists(), name
    shown_rows = page_tables(site / "floor-run-default.html")["table-5_1"]
    with open(site / "tables" / "floor-run-default-table-5_1.csv") as f:
        assert list(csv.reader(f)) == [[c.replace("–", "") for c in row] for row in shown_rows]
    tex = (site / "tables" / "floor-run-default-table-5_1.tex").read_text()
    assert "\\begin{tabular}{lrrrrrr}" in tex and "i20\\_ratio" in tex


def test_the_run_s_provenance_is_on_its_pages_and_an_older_run_says_not_recorded(planted, tmp_path):
    root, _ = planted
    record = json.loads((root / "run" / "summary.json").read_text())["provenance"]
    page = (root / "site" / "floor-run-default.html").read_text()
    assert record["commit"] and record["commit"] in page
    assert record["config_hash"] in page and "not recorded" not in page.split("Where these numbers")[1]
    assert record["config"]["methods"]["gray9"]["options"]["stop_search_px"] == 16
    small_run(tmp_path / "old", methods=("gray9",))
    build_site([tmp_path / "old"], tmp_path / "site")
    old = (tmp_path / "site" / "method-gray9.html").read_text()
    assert "configuration in old" in old and "not recorded" in old


def test_a_folder_that_is_no_run_is_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty"), "--out", str(tmp_path / "site")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a run folder" in err and "Traceback" not in err
    assert main(["report", str(tmp_path / "missing"), "--out", str(tmp_path / "site")]) == 2
    assert "no such run folder" in capsys.readouterr().err


def test_a_site_written_again_keeps_no_page_of_a_floor_the_runs_no_longer_hold(planted, tmp_path):
    root, _ = planted
    site = tmp_path / "site"
    build_site([root / "run"], site)
    for stale in ("floor-run-gone.html", "tables/floor-run-gone-thresholds.csv", "data/floor-run-gone.json"):
        (site / stale).write_text("from an older run")
    (site / "notes.txt").write_text("the user's own")
    build_site([root / "run"], site)
    assert not any((site / stale).exists() for stale in ("floor-run-gone.html", "tables/floor-run-gone-"
                                                         "thresholds.csv", "data/floor-run-gone.json"))
    assert (site / "notes.txt").exists() and (site / "floor-run-default.html").exists()


def test_latex_escapes_its_special_characters():
    assert latex_escape("i20_ratio 95 % & #1") == r"i20\_ratio 95 \% \& \#1"


# The committed site against the committed runs (regenerated together by `make report`).

def test_the_index_cells_are_the_runs_own_outcomes():
    suite = json.loads((RESULTS / "suite" / "summary.json").read_text())
    default = json.loads((RESULTS / "default" / "summary.json").read_text())
    rows = as_dicts(page_tables(SITE / "index.html")["floors-methods"])
    assert {r["floor"] for r in rows} == {"default", *suite["floors"]}
    for row in rows:
        for method in suite["methods"]:
            d = (default["outcomes"][method][row["crop"]] if row["run"] == "default"
                 else suite["decisions"][method][row["floor"]])
            assert row[method] == f"{shown(d['located_right'])} / {shown(d['false'])} / {shown(d['declined'])}"
    fair = as_dicts(page_tables(SITE / "index.html")["fair-recall-suite"])
    assert fair
    for row in fair:
        assert row["default recall %"] == shown(suite["fair_recall"][row["floor"]]["recall_pct"])


def test_the_thesis_tables_and_thresholds_equal_the_summary_and_the_trials():
    default = json.loads((RESULTS / "default" / "summary.json").read_text())
    tables = page_tables(SITE / "floor-default-default.html")
    for key in ("5.1", "5.2", "5.3", "5.4"):
        rows = as_dicts(tables[f"table-{key.replace('.', '_')}"])
        assert {row["method"] for row in rows} == set(default["tables"][key]), key
        for row in rows:
            for column, value in default["tables"][key][row["method"]].items():
                assert row[f"{column} %"] == shown(value)
    import pandas as pd

    trials = pd.read_csv(RESULTS / "suite" / "asphalt" / "trials.csv")
    on = trials[(trials["set"] != "offmap") & (trials["part"] == "full")]
    thresholds = as_dicts(page_tables(SITE / "floor-suite-asphalt.html")["thresholds"])
    assert thresholds, "the asphalt page has no thresholds rows"
    for row in thresholds:
        cell = on[(on["method"] == row["method"]) & (on["crop"] == row["crop"])]
        assert row["within 5 mm %"] == shown(round(100 * float((cell["located"] & (cell["error_mm"] <= 5)).mean()), 2))


def test_a_drive_page_shows_the_tracking_table_s_row():
    data = json.loads((RESULTS / "tracking" / "tracking.json").read_text())
    row = next(r for r in data["rows"] if r["floor"] == "laminate")
    shown_rows = dict(page_tables(SITE / "tracking-tracking-laminate.html")["drive"][1:])
    assert shown_rows["frames/s"] == shown(row["frames_per_s"])
    assert shown_rows["ms per frame, p99"] == shown(row["tracker_ms_p99"])
    assert shown_rows["within 10 mm after the first fix %"] == shown(row["within_10mm_pct"])
