"""`groundmap bench` end to end on a tiny dataset: rows, drift, resume, failures, locks, kills."""

import os
import signal
import subprocess
import time

import pandas as pd
import pytest

from groundmap.bench._lock import LOCK_NAME
from groundmap.bench._trials import COLUMNS
from support.bench import (
    TINY_ARGS,
    child_command,
    dataset_args,
    groundmap,
    make_dataset,
    register_test_methods,
    use_plugin,
)

N_TRIALS = 6 * 2 + 4 * 3 + 3 * 2          # queries × crops + within × parts + off-map × crops


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    use_plugin(monkeypatch, tmp_path)
    register_test_methods()
    return make_dataset(tmp_path / "data", column_shift_px=(0.0, 4.0))


def bench(paths, out, *extra, methods="example_mean"):
    return groundmap(["bench", *dataset_args(paths), *TINY_ARGS, "--methods", methods, "--workers", "1",
                      "--out", str(out), "--quiet", *extra])


def test_plugin_method_runs_through_the_whole_harness(tiny, tmp_path):
    out = tmp_path / "out"
    assert bench(tiny, out) == 0
    trials = pd.read_csv(out / "trials.csv")
    assert list(trials.columns) == COLUMNS and len(trials) == N_TRIALS
    assert set(trials["method"]) == {"example_mean"} and set(trials["set"]) == {"queries", "offmap"}
    assert set(trials["crop"]) == {"24x32", "12x16", "16x32"}
    assert sorted(trials.loc[trials["crop"] == "16x32", "part"].unique()) == ["bottom", "middle", "top"]
    within = trials[trials["split"] == "within"]
    assert within["correct"].all()
    offmap = trials[trials["set"] == "offmap"]
    assert offmap["true_x_px"].isna().all() and not offmap["correct"].any()
    for name in ("tables.md", "summary.json", "figures/map_example_mean.png",
                 "figures/error_cdf.png", "figures/table_5_1.png", "groups/data__example_mean.csv"):
        assert (out / name).exists(), name
    assert len(list((out / "maps").glob("example_mean-*.gmap"))) == 1
    assert not (out / LOCK_NAME).exists()


def test_locate_variants_of_a_method_share_one_map(tiny, tmp_path):
    """``min_score`` is a locate-time field of the example method: a variant changing only it is
    located in the same map, built once."""
    matrix = tmp_path / "matrix.toml"
    matrix.write_text('tolerance_mm = 3\ncrops = ["24x32"]\nparts = ["full"]\n'
                      'methods = ["example_mean", {label = "strict", method = "example_mean", '
                      'config = {min_score = 1.01}}]\n'
                      f'[datasets.data]\nsurvey = "{tiny["survey"]}"\nqueries = "{tiny["queries"]}"\n'
                      f'offmap = "{tiny["offmap"]}"\n')
    out = tmp_path / "out"
    assert groundmap(["bench", "--matrix", str(matrix), *TINY_ARGS, "--workers", "1", "--out", str(out),
                      "--quiet", "--no-figures"]) == 0
    assert len(list((out / "maps").glob("*.gmap"))) == 1
    trials = pd.read_csv(out / "trials.csv")
    plain, strict = (trials[trials["method"] == m].reset_index(drop=True) for m in ("example_mean", "strict"))
    assert len(plain) == len(strict) == N_TRIALS and plain["located"].any() and not strict["located"].any()
    assert (plain["score"] == strict["score"]).all() and (plain["build_s"] == strict["build_s"]).all()


def test_mosaic_drift_does_not_count_but_shows_in_the_floor_error(tiny, tmp_path):
    """Column 1's recorded x is 4 px off, so the mosaic paints it 4 px away from column 0's frame."""
    bench(tiny, tmp_path / "out", "--no-figures")
    trials = pd.read_csv(tmp_path / "out" / "trials.csv")
    within = trials[(trials["split"] == "within") & (trials["part"] == "full")]
    column1 = within["true_x_m"] > 0.2
    assert within["error_mm"].max() < 0.01
    assert within.loc[column1, "floor_error_mm"].min() == pytest.approx(5.0, abs=0.01)   # 4 px × 1.25 mm
    assert within.loc[~column1, "floor_error_mm"].max() < 0.01


def test_without_true_survey_poses_truth_falls_back_to_recorded_poses(tmp_path, monkeypatch):
    use_plugin(monkeypatch, tmp_path)
    paths = make_dataset(tmp_path / "data", column_shift_px=(0.0, 4.0), true_poses=False)
    bench(paths, tmp_path / "out", "--no-figures")
    trials = pd.read_csv(tmp_path / "out" / "trials.csv")
    within = trials[(trials["split"] == "within") & (trials["part"] == "full")]
    column1 = within["true_x_m"] > 0.2
    assert within.loc[column1, "error_mm"].min() == pytest.approx(5.0, abs=0.01)
    assert within.loc[~column1, "error_mm"].max() < 0.01


def test_resume_keeps_finished_groups_and_force_redoes_them(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert bench(tiny, out, "--no-figures") == 0
    group = out / "groups" / "data__example_mean.csv"
    first = group.stat().st_mtime_ns, (out / "trials.csv").read_bytes()
    capsys.readouterr()
    assert bench(tiny, out, "--no-figures") == 0
    assert "1 finished group(s) kept" in capsys.readouterr().err
    assert group.stat().st_mtime_ns == first[0] and (out / "trials.csv").read_bytes() == first[1]
    assert bench(tiny, out, "--no-figures", "--tolerance-mm", "0.001") == 0     # metrics only: no re-run
    assert "kept" in capsys.readouterr().err
    assert not pd.read_csv(out / "trials.csv")["correct"].all()
    assert bench(tiny, out, "--no-figures", "--force") == 0
    assert "kept" not in capsys.readouterr().err
    assert group.stat().st_mtime_ns != first[0]


def test_a_method_that_raises_or_answers_nan_is_that_trial_s_error_and_the_run_goes_on(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    assert bench(tiny, out, "--no-figures", methods="example_mean,example_broken,example_nan") == 0
    trials = pd.read_csv(out / "trials.csv")
    by = {m: rows.set_index(["set", "crop", "part", "query"]).sort_index() for m, rows in trials.groupby("method")}
    broken, mean, nan = by["example_broken"], by["example_mean"], by["example_nan"]
    assert len(broken) == len(mean) == len(nan) == N_TRIALS and (broken["verdict"] == "error").all()
    assert not broken["located"].any() and not broken["correct"].any() and mean["located"].any()
    errors = nan["verdict"] == "error"
    assert 0 < errors.sum() < N_TRIALS and not nan.loc[errors, "located"].any()
    assert nan.loc[errors, "est_x_px"].isna().all()
    assert (nan.loc[~errors, "correct"] == mean.loc[~errors, "correct"]).all()   # the other answers stand
    err = capsys.readouterr().err
    assert err.count("example_broken raised an error or gave no number on") == 1
    assert f"example_nan raised an error or gave no number on {errors.sum()} of its {N_TRIALS}" in err
    tables = (out / "tables.md").read_text()
    assert f"- `example_broken`: {N_TRIALS} of {N_TRIALS}" in tables
    assert f"- `example_nan`: {errors.sum()} of {N_TRIALS}" in tables and "example_mean`:" not in tables
    assert not list(out.rglob("*.tmp")) and not (out / LOCK_NAME).exists()


def test_lock_refuses_a_concurrent_run_and_takes_over_a_stale_one(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(["sleep", "30"])
    try:
        (out / LOCK_NAME).write_text(f"{holder.pid} {os.uname().nodename}\n")
        assert bench(tiny, out) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and f"another groundmap bench (pid {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()
    assert bench(tiny, out, "--no-figures") == 0
    assert f"taking over the stale lock of pid {holder.pid}" in capsys.readouterr().err
    assert not (out / LOCK_NAME).exists()


def test_sigkill_mid_run_leaves_no_torn_table_and_resumes(tiny, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["bench", *dataset_args(tiny), *TINY_ARGS, "--methods", "example_mean,example_slow",
            "--workers", "1", "--out", str(out), "--quiet", "--no-figures"]
    env = {**os.environ, "BENCH_TEST_SLEEP_S": "0.5"}
    child = subprocess.Popen(child_command(argv), env=env, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not (out / "groups" / "data__example_mean.json").exists():
            assert child.poll() is None and time.monotonic() < deadline, child.stderr.read().decode()
            time.sleep(0.05)
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.wait()
        child.stderr.close()
    assert not (out / "trials.csv").exists() and (out / LOCK_NAME).exists()
    slow_map, = (out / "maps").glob("example_slow-*.gmap")
    built = slow_map.stat().st_mtime_ns
    assert groundmap(argv) == 0
    assert slow_map.stat().st_mtime_ns == built          # the interrupted group's map is reused
    err = capsys.readouterr().err
    assert "taking over the stale lock" in err and "1 finished group(s) kept" in err
    trials = pd.read_csv(out / "trials.csv")
    assert len(trials) == 2 * N_TRIALS and set(trials["method"]) == {"example_mean", "example_slow"}


def test_missing_default_dataset_is_recorded_first(tmp_path, monkeypatch, capsys):
    use_plugin(monkeypatch, tmp_path)
    calls = []

    def fake_record(out_dir, *, progress=None, **recipe):
        calls.append((out_dir, recipe))
        return make_dataset(out_dir)

    monkeypatch.setattr("groundmap.datasets.synthetic._dataset.record_dataset", fake_record)
    folder = tmp_path / "data" / "default"
    matrix = tmp_path / "matrix.toml"
    matrix.write_text(f"""
tolerance_mm = 3
crops = ["24x32"]
parts = ["full"]
methods = ["example_mean"]
[datasets.default]
survey = "{folder / 'survey.mcap'}"
queries = "{folder / 'queries.mcap'}"
offmap = "{folder / 'offmap.mcap'}"
synthetic = {{ floor = "laminate", seed = 3, floor_size_mm = 1200 }}
""")
    out = tmp_path / "out"
    argv = ["bench", "--matrix", str(matrix), "--workers", "1", "--out", str(out), "--quiet", "--no-figures"]
    assert groundmap(argv) == 0
    assert calls == [(folder, {"floor": "laminate", "seed": 3, "floor_size_mm": 1200})]
    assert "recording the synthetic dataset 'default'" in capsys.readouterr().err
    assert len(pd.read_csv(out / "trials.csv")) == 6 + 3
    assert groundmap(argv) == 0 and len(calls) == 1


@pytest.mark.parametrize("extra, message", [
    (["--crops", "24by32"], "HxW"),
    (["--parts", "left"], "choose one or more"),
    (["--out", "/proc/forbidden"], "cannot write"),
])
def test_bad_arguments_are_one_line_errors(tiny, tmp_path, capsys, extra, message):
    argv = ["bench", *dataset_args(tiny), "--methods", "example_mean", "--out", str(tmp_path / "o"), *extra]
    assert groundmap(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("groundmap: error:")


def test_missing_session_file_is_a_one_line_error(tmp_path, capsys):
    argv = ["bench", "--survey", str(tmp_path / "nope.mcap"), "--queries", str(tmp_path / "q.mcap"),
            "--out", str(tmp_path / "o")]
    assert groundmap(argv) == 2
    assert "nope.mcap: no such file" in capsys.readouterr().err
