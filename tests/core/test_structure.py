"""The pruned-tree structure of the hard budgets (``ibtree/core/structure.py``): the gain nodes
of every level and how they connect, checked node by node against a plain walk over the
levels' arrays."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import ibtree
from ibtree.core.structure import children_of, inside_children, inside_grid, masks_from_flat, tree_structure


def children_by_loop(shape, level, depth, grid, below):
    """For every node of a level: its children (index tuples) that exist and meet the grid."""
    out = {}
    for node in itertools.product(*map(range, shape)):
        kids = []
        for offset in itertools.product((0, 1), repeat=len(shape)):
            child = tuple(2 * i + c for i, c in zip(node, offset))
            if all(c < b for c, b in zip(child, below)) and all(
                (c << (depth - level - 1)) < g for c, g in zip(child, grid)
            ):
                kids.append(child)
        out[node] = kids
    return out


@pytest.mark.parametrize("grid", [(5, 7), (8, 8), (13,), (3, 5, 6)])
def test_gain_nodes_children_and_leaf_counts_by_a_plain_walk(grid):
    occupancy = np.random.default_rng(len(grid)).random(grid) ** 4
    occupancy[tuple(slice(0, max(1, s // 2)) for s in grid)] = 0.25  # a block without gain
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(occupancy))
    structure = tree_structure(levels)
    depth = levels.depth
    shapes = [levels.a[k].shape for k in range(depth)] + [grid]
    # A node has gain below it iff a(t) > 0 somewhere in its subtree: walk up from every level.
    gain = [np.asarray(levels.a[k]) > 0 for k in range(depth)]
    for k in range(depth - 2, -1, -1):
        for node in itertools.product(*map(range, shapes[k])):
            kids = children_by_loop(shapes[k], k, depth, grid, shapes[k + 1])[node]
            gain[k][node] |= any(gain[k + 1][kid] for kid in kids)
    for k in range(depth):
        kids = children_by_loop(shapes[k], k, depth, grid, shapes[k + 1])
        flat = np.flatnonzero(gain[k].reshape(-1))
        np.testing.assert_array_equal(structure.nodes[k], flat)
        np.testing.assert_array_equal(structure.gain[k], np.asarray(levels.a[k]).reshape(-1)[flat])
        for row, index in enumerate(flat.tolist()):
            node = np.unravel_index(index, shapes[k])
            ranked = [
                int(np.searchsorted(structure.nodes[k + 1], np.ravel_multi_index(kid, shapes[k + 1])))
                for kid in kids[node]
                if k + 1 < depth and gain[k + 1][kid]
            ]
            assert sorted(c for c in structure.children[k][row].tolist() if c >= 0) == sorted(ranked)
            assert structure.shift[k][row] == len(kids[node]) - len(ranked)


def test_the_helpers_against_loops():
    array = np.arange(15).reshape(3, 5)
    stacked = children_of(array, (2, 3), -1)
    for c, offset in enumerate(itertools.product((0, 1), repeat=2)):
        for node in itertools.product(range(2), range(3)):
            child = tuple(2 * i + o for i, o in zip(node, offset))
            inside = child[0] < 3 and child[1] < 5
            assert stacked[(c, *node)] == (array[child] if inside else -1)
    # A node of level 2 of depth 3 starts at cell 2 i: it meets the grid iff 2 i < extent.
    assert inside_grid((2, 4), 2, 3, (3, 5)).tolist() == [[2 * i < 3 and 2 * j < 5 for j in range(4)] for i in range(2)]
    counts = inside_children((2, 3), 1, 3, (5, 7), (3, 4))
    by_loop = children_by_loop((2, 3), 1, 3, (5, 7), (3, 4))
    assert counts.tolist() == [[len(by_loop[(i, j)]) for j in range(3)] for i in range(2)]


def test_masks_from_flat_mark_the_chosen_gain_nodes():
    levels = ibtree.compute_levels(ibtree.Problem.from_occupancy(np.random.default_rng(1).random((6, 6))))
    structure = tree_structure(levels)
    chosen = [np.arange(n.size) % 2 == 0 for n in structure.nodes]
    for k, mask in enumerate(masks_from_flat(structure, chosen)):
        assert mask.shape == structure.shapes[k]
        np.testing.assert_array_equal(np.flatnonzero(mask.reshape(-1)), structure.nodes[k][chosen[k]])
