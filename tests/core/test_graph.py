"""The leaf graph against a brute-force box-touching test, and leaf_of against the encoder."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ibtree
from ibtree.core.graph import leaf_graph, neighbour_offsets
from ibtree.errors import InputError


def random_tree(seed: int, ndim: int):
    """A pruned tree of a random map with homogeneous patches (so leaves of many sizes)."""
    rng = np.random.default_rng(seed)
    side = {2: 12, 3: 6}[ndim]
    shape = tuple(int(v) for v in rng.integers(1, side + 1, size=ndim))
    block = 1 << int(rng.integers(0, 3))
    coarse = rng.choice([0.0, 1.0, 0.3], size=tuple(-(-n // block) for n in shape))
    for axis in range(ndim):
        coarse = np.repeat(coarse, block, axis=axis)
    occupancy = coarse[tuple(slice(0, n) for n in shape)]
    beta = float(rng.choice([2.0, 5.0, 20.0, math.inf]))
    return ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), beta)


def brute_force_adjacency(tree, corners: bool) -> dict[tuple[int, int], float]:
    """Every pair of leaves whose boxes touch, by comparing the boxes themselves (O(n^2))."""
    size = 2 ** (tree.depth - tree.leaves[:, 0])
    lower = tree.leaves[:, 1:] * size[:, None]
    upper = np.minimum(lower + size[:, None], np.array(tree.shape))
    edges = {}
    for u, v in itertools.combinations(range(tree.n_leaves), 2):
        low = np.maximum(lower[u], lower[v])
        high = np.minimum(upper[u], upper[v])
        if (low > high).any():
            continue  # apart along some axis
        touching_axes = int((low == high).sum())  # closed boxes meet only on the boundary there
        if touching_axes == 0:
            raise AssertionError("leaves overlap")
        if touching_axes == 1 or corners:
            centre_u = (lower[u] + upper[u]) / 2
            centre_v = (lower[v] + upper[v]) / 2
            edges[(u, v)] = math.dist(centre_u, centre_v)
    return edges


@settings(max_examples=60)
@given(st.integers(0, 2**31 - 1), st.sampled_from([2, 3]), st.booleans())
def test_leaf_graph_matches_brute_force_box_touching(seed, ndim, corners):
    tree = random_tree(seed, ndim)
    connectivity = {2: (4, 8), 3: (6, 26)}[ndim][corners]
    graph = tree.leaf_graph(connectivity=connectivity)
    expected = brute_force_adjacency(tree, corners)
    assert graph.shape == (tree.n_leaves, tree.n_leaves)
    dense = graph.toarray()
    np.testing.assert_array_equal(dense, dense.T)
    got = {(int(u), int(v)): float(dense[u, v]) for u, v in zip(*np.nonzero(np.triu(dense)))}
    assert got.keys() == expected.keys()
    for key, weight in expected.items():
        assert got[key] == pytest.approx(weight, rel=1e-12)


def test_leaf_graph_of_mixed_sizes_by_hand():
    # A 4 x 4 grid: one 2 x 2 leaf at the top left, every other cell a leaf of its own.
    leaves = [[1, 0, 0]] + [[2, r, c] for r in range(4) for c in range(4) if r >= 2 or c >= 2]
    graph = leaf_graph(leaves, 2, (4, 4), connectivity=4)
    big = 0
    neighbours = sorted(leaves[j][1:] for j in graph.indices[graph.indptr[big] : graph.indptr[big + 1]])
    # The 2 x 2 block touches cells (0, 2), (1, 2) on its right and (2, 0), (2, 1) below.
    assert neighbours == [[0, 2], [1, 2], [2, 0], [2, 1]]
    corner = leaf_graph(leaves, 2, (4, 4), connectivity=8)
    row = corner[[big]].toarray()[0]
    diagonal = leaves.index([2, 2, 2])
    assert row[diagonal] == pytest.approx(math.dist((1.0, 1.0), (2.5, 2.5)))


def test_padding_leaves_are_not_vertices():
    # A 3 x 3 grid pads to 4 x 4; the leaves outside the grid are not reported, so the
    # graph's size is the number of leaves meeting the grid and centres are cropped.
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((3, 3))), math.inf)
    assert tree.n_leaves == 1
    assert tree.leaf_graph().shape == (1, 1) and tree.leaf_graph().nnz == 0


@settings(max_examples=40)
@given(st.integers(0, 2**31 - 1), st.sampled_from([2, 3]))
def test_leaf_of_matches_the_encoder(seed, ndim):
    tree = random_tree(seed, ndim)
    cells = np.indices(tree.shape).reshape(ndim, -1).T
    np.testing.assert_array_equal(tree.leaf_of(cells), tree.encoder.ravel())


def test_leaf_of_rejects_cells_outside_the_grid():
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(np.zeros((3, 5))), 10)
    with pytest.raises(InputError, match=r"cell \[3, 0\] is outside the grid of shape \(3, 5\)"):
        tree.leaf_of([[0, 0], [3, 0]])
    with pytest.raises(InputError, match="outside"):
        tree.leaf_of([[0, -1]])
    with pytest.raises(InputError, match="shape"):
        tree.leaf_of([[0, 0, 0]])


def test_neighbour_offsets_count_and_reject_bad_connectivity():
    assert [len(neighbour_offsets(d, c)) for d, c in ((2, 4), (2, 8), (3, 6), (3, 26))] == [2, 4, 3, 13]
    with pytest.raises(InputError, match="connectivity"):
        neighbour_offsets(2, 6)
