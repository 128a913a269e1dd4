"""Node bookkeeping of a live tree (``ibtree/live/nodes.py``): rows ``(level, i_0, ...)`` and
flat indices against plain loops, row sets, and the leaves of an interior mask against the
leaves a fresh Q-tree search reports."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import ibtree
from ibtree.live.nodes import leaf_rows, node_rows, rows_in, rows_of_ids, sorted_rows


def test_node_rows_unravel_flat_indices_in_c_order():
    shape = (3, 4, 2)
    flat = np.array([0, 5, 23, 9])
    expected = [[7, *index] for index in (np.unravel_index(i, shape) for i in flat.tolist())]
    assert node_rows(7, flat, shape).tolist() == [[int(v) for v in row] for row in expected]


def test_rows_of_ids_walk_the_levels_one_after_another():
    shapes = np.array([[1, 1, 1], [2, 2, 1], [3, 4, 1]])  # a 2-D tree: levels 0, 1 and the cells
    offsets = np.array([0, 1, 5])
    by_loop = [
        [level, *index]
        for level, shape in enumerate(shapes.tolist())
        for index in itertools.product(range(shape[0]), range(shape[1]))
    ]
    ids = np.array([16, 0, 3, 5, 11])
    assert rows_of_ids(ids, offsets, shapes, 2).tolist() == [by_loop[i] for i in ids.tolist()]
    assert rows_of_ids(np.zeros(0, np.int64), offsets, shapes, 2).shape == (0, 3)


def test_sorted_rows_and_membership():
    rows = np.array([[2, 1, 0], [0, 0, 0], [2, 0, 3], [1, 1, 1]])
    assert sorted_rows(rows).tolist() == sorted(rows.tolist())
    table = np.array([[2, 0, 3], [1, 1, 1], [5, 5, 5]])
    assert rows_in(rows, table).tolist() == [row in table.tolist() for row in rows.tolist()]
    assert rows_in(rows, np.zeros((0, 3), np.int64)).tolist() == [False] * 4


@pytest.mark.parametrize("shape", [(8, 8), (5, 7), (13,), (4, 3, 6)])
def test_leaf_rows_are_the_leaves_of_a_fresh_search(shape):
    occupancy = np.random.default_rng(len(shape)).random(shape) ** 3
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy), 20.0)
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    interior = [np.zeros(levels.a[k].shape, dtype=bool) for k in range(levels.depth)]
    for level, *index in tree.interior.tolist():
        interior[level][tuple(index)] = True
    assert leaf_rows(interior, shape, levels.depth).tolist() == sorted(tree.leaves.tolist())
