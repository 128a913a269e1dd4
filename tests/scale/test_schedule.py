"""Running chunks on Dask (``ibtree/scale/schedule.py``): the local threads and processes
schedulers and a LocalCluster of two workers give the in-memory solve."""

from __future__ import annotations

import pytest

import ibtree
from handmade import assert_same_solution, clear_beta
from ibtree.scale.solve import solve_chunked

zarr = pytest.importorskip("zarr")


SEARCHES = {"qtree": ibtree.q_tree_search, "greedy": ibtree.greedy_search}


# -- Dask ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("scheduler", ["threads", "processes"])
def test_dask_local_schedulers_give_the_in_memory_solve(small_zarr_map, scheduler):
    pytest.importorskip("dask")
    path, levels = small_zarr_map
    beta = clear_beta(levels, 60.0, ibtree.q_tree_search)
    chunked = solve_chunked(ibtree.io.rasters.open_raster(path), beta, chunk_side=64, scheduler=scheduler)
    assert chunked.n_chunks == 25
    assert_same_solution(chunked, ibtree.q_tree_search(levels, beta))


def test_dask_distributed_local_cluster_of_two_workers_gives_the_in_memory_solve(small_zarr_map):
    distributed = pytest.importorskip("distributed")
    path, levels = small_zarr_map
    source = ibtree.io.rasters.open_raster(path)
    # Workers in this process (quick to start and stop); their tasks still go through the
    # scheduler, and the source crosses to them serialised.
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=False,
            dashboard_address=":0",
            protocol="tcp://",
            host="127.0.0.1",
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        for algorithm, search in SEARCHES.items():
            beta = clear_beta(levels, 60.0, search)
            chunked = solve_chunked(source, beta, algorithm=algorithm, chunk_side=64, scheduler=client)
            assert_same_solution(chunked, search(levels, beta))
        # Both workers took part.
        executed = client.run(lambda dask_worker: dask_worker.state.executed_count)
        assert len(executed) == 2 and min(executed.values()) > 0
