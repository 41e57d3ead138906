"""Pair registration on a Dask cluster: the same mosaic as in this process."""

import numpy as np
import pytest
from distributed import Client, LocalCluster, get_task_stream

from groundmap import _parallel
from groundmap.errors import UserError
from groundmap.methods.core._features import i20_ratio
from groundmap.methods.mosaic._options import MosaicOptions
from groundmap.methods.mosaic._pair_pool import pair_scheduler
from groundmap.methods.mosaic._pipeline import mosaic_global
from support.surveys import grid_survey


def test_pairs_registered_on_a_loopback_cluster_give_the_same_mosaic():
    survey, _ = grid_survey(seed=3)
    local = mosaic_global(survey, i20_ratio, options=MosaicOptions(null_samples=150))
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        with get_task_stream(client) as stream, pair_scheduler(cluster.scheduler_address):
            remote = mosaic_global(survey, i20_ratio, options=MosaicOptions(null_samples=150))
        workers = {task["worker"] for task in stream.data if "register_pair" in str(task["key"])}
        ran = sum("register_pair" in str(task["key"]) for task in stream.data)
    assert ran >= len(local.report["pairs"]) and len(workers) == 2   # on both workers of the cluster
    assert np.array_equal(local.placements, remote.placements, equal_nan=True)
    assert local.report["pairs"] == remote.report["pairs"]
    assert np.array_equal(local.features, remote.features)


def test_an_unreachable_scheduler_is_one_clear_error(monkeypatch):
    monkeypatch.setattr(_parallel, "SCHEDULER_TIMEOUT", "0.5s")     # nothing listens there: no need to wait long
    survey, _ = grid_survey(seed=3)
    with pair_scheduler("tcp://127.0.0.1:9"), pytest.raises(UserError, match="--scheduler tcp://127.0.0.1:9"):
        mosaic_global(survey, i20_ratio, options=MosaicOptions(null_samples=150))
