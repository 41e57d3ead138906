"""`groundmap bench --suite`: floors × sets through the one runner, the leaderboard, failures kept as "—"."""

import json

import numpy as np
import pandas as pd
import pytest

from groundmap.bench._suite import load_suite, parse_suite
from groundmap.bench._suite_plots import pareto_front
from groundmap.datasets import UserError
from support.bench import groundmap, make_dataset, register_test_methods, use_plugin


def _suite_file(tmp_path, floors=("one", "two"), methods=("example_mean", "example_broken")):
    """A suite of tiny planted datasets; the 'hard' set is the queries again (the same truth). Each floor's
    recipe is a small (1.2 m) parquet floor: the off-map copies are looked for in it (it holds none of the
    planted texture) in a second instead of the default floor's five."""
    data = tmp_path / "data"
    for k, name in enumerate(floors):
        paths = make_dataset(data / name, seed=k)
        (data / name / "hard.mcap").write_bytes(paths["queries"].read_bytes())
        (data / name / "floor.png").write_bytes(b"")        # no picture: the plot shows only frames
    text = "\n".join([
        "tolerance_mm = 3", 'crops = ["24x32", "12x16"]', 'leaderboard_crop = "12x16"',
        f"methods = {list(methods)!r}".replace("'", '"'), f'data = "{data}"',
        *[f"[floors.{name}]\nfloor = \"parquet\"\nfloor_size_mm = 1200" for name in floors]])
    path = tmp_path / "suite.toml"
    path.write_text(text + "\n")
    return path


def test_packaged_suite_names_every_floor_and_its_sets():
    suite = load_suite()
    names = [d.name for d in suite.matrix.datasets]
    assert {"parquet", "laminate", "terrazzo", "asphalt", "wood_planks", "glazed_tiles", "brushed_concrete",
            "ring_concrete", "warehouse_concrete", "plank_deck", "stone"} <= set(names)
    for spec in suite.matrix.datasets:
        assert spec.hard.endswith(f"{spec.name}/hard.mcap") and spec.offmap.endswith("offmap.mcap")
        assert spec.recipe()["hard"] is True
    assert suite.leaderboard_crop in suite.matrix.crops and suite.matrix.parts == ("full",)


def test_suite_runs_every_set_and_counts_a_raising_method_s_trials_as_errors(tmp_path, monkeypatch):
    use_plugin(monkeypatch, tmp_path)
    register_test_methods()
    out = tmp_path / "out"
    argv = ["bench", "--suite", str(_suite_file(tmp_path)), "--workers", "1", "--out", str(out), "--quiet"]
    assert groundmap(argv) == 0
    trials = pd.read_csv(out / "one" / "trials.csv")
    assert set(trials["set"]) == {"queries", "hard", "offmap"}
    assert set(trials["method"]) == {"example_mean", "example_broken"}   # a raising locate: that trial's error
    assert (trials.loc[trials["method"] == "example_broken", "verdict"] == "error").all()
    trials = trials[trials["method"] == "example_mean"]
    # 6 queries and 6 hard queries × 2 crops, 3 off-map × 2 crops; the planted truth is recovered
    assert len(trials) == 6 * 2 * 2 + 3 * 2
    on = trials[trials["set"] != "offmap"]
    assert on.loc[on["split"] == "within", "correct"].all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["leaderboard"]["example_broken"]["one/normal"]["correct"] == 0 and not summary["failures"]
    assert summary["trial_errors"]["one"] == {"example_broken": [30, 30]}
    assert "- `example_broken`: 30 of 30" in (out / "one" / "tables.md").read_text()
    board = (out / "leaderboard.md").read_text()
    assert "| example_broken | 0.0 (0.0) |" in board and "- `example_broken` on two: 30 of 30" in board
    assert "**" in board                                     # the best cell of a column is marked
    import cv2

    picture = cv2.imread(str(out / "one" / "figures" / "map_example_mean.png"))  # the map, its answers drawn
    assert picture is not None and picture.std() > 5
    assert (out / "precision_recall.png").stat().st_size > 0 and (out / "accuracy_vs_ms.png").exists()
    assert (out / "one" / "floor.png").exists() and "Table 5.1" in (out / "two" / "tables.md").read_text()


def test_bad_suite_is_one_clear_error(tmp_path):
    base = {"tolerance_mm": 10, "crops": ["20x30"], "leaderboard_crop": "20x30", "methods": ["gray9"],
            "data": "d", "floors": {"asphalt": {}}}
    parse_suite(base)
    with pytest.raises(UserError, match="leaderboard_crop"):
        parse_suite({**base, "leaderboard_crop": "10x10"})
    with pytest.raises(UserError, match="unknown key"):
        parse_suite({**base, "floors": {"asphalt": {"colour": 1}}})
    with pytest.raises(UserError, match="missing key"):
        parse_suite({k: v for k, v in base.items() if k != "data"})
    assert groundmap(["bench", "--suite", str(tmp_path / "none.toml")]) == 2


def test_pareto_front_keeps_only_points_nothing_beats():
    points = np.array([[1.0, 50.0], [2.0, 40.0], [3.0, 70.0], [0.5, 10.0], [4.0, 70.0]])
    assert pareto_front(points).tolist() == [3, 0, 2]


def test_a_users_suite_records_beside_itself_and_the_shipped_one_in_the_working_directory(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "s.toml").write_text('tolerance_mm = 10\ncrops = ["120x160"]\nleaderboard_crop = "120x160"\n'
                                   'methods = ["gray9"]\ndata = "recordings"\n[floors.asphalt]\n')
    monkeypatch.chdir(tmp_path)
    (spec,) = load_suite("study/s.toml").matrix.datasets
    assert spec.survey == str(folder / "recordings" / "asphalt" / "survey.mcap")
    assert all(d.survey.startswith("data/suite/") for d in load_suite().matrix.datasets)


def test_floors_are_readied_a_floor_per_process_and_their_copies_equal_those_found_here(tmp_path, monkeypatch):
    from groundmap.bench._runner import find_copies, prepare
    from groundmap.bench._suite import ready_floors

    use_plugin(monkeypatch, tmp_path)
    register_test_methods()
    suite = load_suite(_suite_file(tmp_path))
    out = tmp_path / "out"
    ready_floors(suite, out, workers=2, progress=False)
    for spec in suite.matrix.datasets:
        here = prepare(spec, tmp_path / "here" / spec.name, suite.matrix)
        (here.folder / "groups").mkdir(parents=True)
        find_copies(here)
        readied = pd.read_csv(out / spec.name / "groups" / "copies.csv", dtype={"set": str, "crop": str})
        pd.testing.assert_frame_equal(readied, here.copies)
        assert len(readied) == 3 * 2          # every off-map view at both crops judged
