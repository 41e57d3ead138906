"""The same definitions give the same rows in-process, on a local process pool and on a Dask cluster."""

import subprocess
import sys

import pandas as pd
import pytest

from support.bench import TINY_ARGS, dataset_args, groundmap, make_dataset, use_plugin

TIMING = ["locate_ms", "build_s"]


def rows(out):
    return pd.read_csv(out / "trials.csv").drop(columns=TIMING)


@pytest.fixture
def setup(tmp_path, monkeypatch):
    use_plugin(monkeypatch, tmp_path)   # also on PYTHONPATH, for worker processes
    paths = make_dataset(tmp_path / "data", column_shift_px=(0.0, 4.0))
    args = ["bench", *dataset_args(paths), *TINY_ARGS, "--methods", "example_mean",
            "--quiet", "--no-figures"]
    assert groundmap([*args, "--workers", "1", "--out", str(tmp_path / "ref")]) == 0
    return tmp_path, args


def test_worker_processes_give_the_same_rows(setup):
    tmp_path, args = setup
    command = [sys.executable, "-m", "groundmap.cli._main",
               *args, "--workers", "2", "--out", str(tmp_path / "pool")]
    subprocess.run(command, check=True, timeout=120)
    pd.testing.assert_frame_equal(rows(tmp_path / "pool"), rows(tmp_path / "ref"))


def test_dask_cluster_gives_the_same_rows(setup):
    distributed = pytest.importorskip("distributed")
    tmp_path, args = setup
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        assert groundmap([*args, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "dask")]) == 0
    pd.testing.assert_frame_equal(rows(tmp_path / "dask"), rows(tmp_path / "ref"))


def test_unreachable_scheduler_is_a_one_line_error(setup, capsys, monkeypatch):
    tmp_path, args = setup
    monkeypatch.setattr("groundmap._parallel.SCHEDULER_TIMEOUT", "0.5s")
    assert groundmap([*args, "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "x")]) == 2
    assert "cannot connect" in capsys.readouterr().err
