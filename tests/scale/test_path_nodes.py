"""The node table of a chunked beta-path (``ibtree/scale/path_nodes.py``): every node's critical
value gives the in-memory tree between every pair of breakpoints."""

from __future__ import annotations

import numpy as np
import pytest

from handmade import BAND, chunk_probe_betas, in_memory, quantised
from ibtree.io.rasters import ArraySource
from ibtree.scale.path import path_chunked

zarr = pytest.importorskip("zarr")


#: Relative distance within which two breakpoints are the same one split by rounding.


@pytest.mark.parametrize("algorithm", ["qtree", "greedy"])
def test_node_table_gives_the_in_memory_tree_between_every_pair_of_breakpoints(tmp_path, algorithm):
    shape = (40, 24)  # the last column of chunks is cut: chains of one-child nodes
    occupancy = quantised(shape, 11)
    occupancy[3, 5] = 0.9
    direct = in_memory(occupancy, algorithm=algorithm)
    store = tmp_path / "nodes.zarr"
    chunked = path_chunked(ArraySource(occupancy), algorithm=algorithm, chunk_side=16, node_table=store)
    assert chunked.node_table == str(store)
    group = zarr.open_group(str(store), mode="r")
    assert group.attrs["ibtree"]["format"] == "ibtree.nodes/1"
    table = [group[f"level_{k}"][...] for k in range(direct.depth)]
    assert [level.shape for level in table] == [level.shape for level in direct.beta_star]
    for beta in chunk_probe_betas(direct.breakpoints):
        for mine, theirs in zip(table, direct.beta_star):
            np.testing.assert_array_equal(beta > mine, beta > theirs)
    # And the values themselves: the same critical value, inf where never expanded.
    for mine, theirs in zip(table, direct.beta_star):
        np.testing.assert_array_equal(np.isinf(mine), np.isinf(theirs))
        finite = np.isfinite(theirs)
        np.testing.assert_allclose(mine[finite], theirs[finite], rtol=BAND)
