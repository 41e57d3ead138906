"""A bench run writes what each map cost (maps.csv) and each query's true heading in the map."""

import numpy as np
import pandas as pd
import pytest

from groundmap.bench._map_costs import COLUMNS, map_row
from groundmap.methods._map import GroundMap
from support.bench import TINY_ARGS, dataset_args, groundmap, make_dataset, register_test_methods, use_plugin


@pytest.fixture
def run(tmp_path, monkeypatch):
    use_plugin(monkeypatch, tmp_path)
    register_test_methods()
    paths = make_dataset(tmp_path / "data")
    out = tmp_path / "out"
    assert groundmap(["bench", *dataset_args(paths), *TINY_ARGS, "--methods", "example_mean",
                      "--workers", "1", "--out", str(out), "--quiet"]) == 0
    return out


def test_maps_csv_holds_each_map_s_build_time_and_size_as_the_map_records_them(run):
    maps = pd.read_csv(run / "maps.csv")
    assert list(maps.columns) == COLUMNS
    assert list(maps["method"]) == ["example_mean"]
    trials = pd.read_csv(run / "trials.csv")
    (path,) = (run / "maps").glob("example_mean-*.gmap")
    whole = GroundMap.load(path, lazy_bytes=float("inf"))
    row = maps.iloc[0]
    assert row["build_s"] == pytest.approx(trials["build_s"].iloc[0], rel=1e-5)
    assert np.isnan(row["mosaic_s"])   # this method records no stages
    assert row["map_mb"] == pytest.approx((whole.features.nbytes + whole.gray.nbytes) / 1e6, abs=1e-3)


def test_a_map_s_recorded_stages_are_read_back_and_a_missing_map_is_unknown(run, tmp_path):
    (path,) = (run / "maps").glob("example_mean-*.gmap")
    whole = GroundMap.load(path, lazy_bytes=float("inf"))
    whole.meta = {**whole.meta, "build_s": 1.5, "bench": {"build_s": 2.0}}
    whole.save(tmp_path / "staged.gmap")
    row = map_row(tmp_path / "staged.gmap", "d", "m")
    assert (row["mosaic_s"], row["build_s"]) == (1.5, 2.0)
    gone = map_row(tmp_path / "gone.gmap", "d", "m")
    assert np.isnan(gone["map_mb"]) and np.isnan(gone["build_s"])


def test_the_true_heading_is_the_query_s_turn_in_the_map_and_unknown_off_it(run):
    trials = pd.read_csv(run / "trials.csv")
    on = trials["set"] != "offmap"
    # the tiny survey and its queries are all square to the floor, and so is the mosaic
    np.testing.assert_allclose(trials.loc[on, "true_yaw"], 0.0, atol=1e-9)
    assert trials.loc[~on, "true_yaw"].isna().all()


def test_a_locate_s_decision_is_timed_apart_from_its_search(tmp_path, monkeypatch):
    import time

    from example_plugin import MeanMosaicNCC

    from groundmap.methods import register
    from groundmap.methods.core._stopwatch import deciding

    use_plugin(monkeypatch, tmp_path)

    class Deciding(MeanMosaicNCC):     # a planted 30 ms decision after its search
        name = "example_deciding"

        def locate(self, gmap, image, **kw):
            est = super().locate(gmap, image, **kw)
            with deciding():
                time.sleep(0.03)
            return est

    register(Deciding)
    paths = make_dataset(tmp_path / "data")
    out = tmp_path / "out"
    assert groundmap(["bench", *dataset_args(paths), *TINY_ARGS, "--methods", "example_deciding,example_mean",
                      "--workers", "1", "--out", str(out), "--quiet"]) == 0
    trials = pd.read_csv(out / "trials.csv")
    planted = trials[trials["method"] == "example_deciding"]
    assert (planted["decide_ms"] >= 30).all() and (planted["decide_ms"] <= planted["locate_ms"]).all()
    assert (trials.loc[trials["method"] == "example_mean", "decide_ms"] == 0).all()   # it times no decision
