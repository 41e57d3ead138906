"""Pair registration on a Dask cluster: the same mosaic as in this process."""

import numpy as np
import pytest
from distributed import Client, LocalCluster, get_task_stream

from groundmap import _parallel
from groundmap.errors import UserError
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.mosaic._options import MosaicRun
from groundmap.methods.mosaic._pipeline import mosaic_global
from support.surveys import grid_survey


def test_pairs_registered_on_a_loopback_cluster_give_the_same_mosaic():
    survey, _ = grid_survey(seed=3)
    local = mosaic_global(survey, i20_ratio, options=MosaicRun(null_samples=150))
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        with get_task_stream(client) as stream:
            remote = mosaic_global(survey, i20_ratio,
                                   options=MosaicRun(null_samples=150, scheduler=cluster.scheduler_address))
        workers = {task["worker"] for task in stream.data if "register_pair" in str(task["key"])}
        ran = sum("register_pair" in str(task["key"]) for task in stream.data)
    assert ran >= len(local.report["pairs"]) and len(workers) == 2   # on both workers of the cluster
    assert np.array_equal(local.placements, remote.placements, equal_nan=True)
    assert local.report["pairs"] == remote.report["pairs"]
    assert np.array_equal(local.features, remote.features)


def test_an_unreachable_scheduler_is_one_clear_error(monkeypatch):
    monkeypatch.setattr(_parallel, "SCHEDULER_TIMEOUT", "0.5s")     # nothing listens there: no need to wait long
    survey, _ = grid_survey(seed=3)
    with pytest.raises(UserError, match="--scheduler tcp://127.0.0.1:9"):
        mosaic_global(survey, i20_ratio, options=MosaicRun(null_samples=150, scheduler="tcp://127.0.0.1:9"))


def test_the_scheduler_given_to_a_build_reaches_every_pair_registration(monkeypatch):
    from groundmap import methods
    from groundmap.methods.mosaic import _frame_stream

    seen = []
    here = _frame_stream.map_pairs

    def spy(*args, scheduler=None, **kwargs):
        seen.append(scheduler)
        return here(*args, **kwargs)          # registered in this process all the same

    monkeypatch.setattr(_frame_stream, "map_pairs", spy)
    survey, _ = grid_survey(seed=3)
    methods.get("i20_ratio_global").build_map(survey, scheduler="tcp://10.0.0.5:8786")
    assert seen and set(seen) == {"tcp://10.0.0.5:8786"}        # the null pairs' chunks and the pairs'
    seen.clear()
    methods.get("i20_ratio_global").build_map(survey)
    assert seen and set(seen) == {None}
