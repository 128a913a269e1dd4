"""Checks on loaded documents (``ibtree/export/validation.py``): leaves accepted exactly when they
tile the grid (decided here by counting the cells each leaf covers), their interior the
search's, and numbers of the right kind and range, each refusal one line naming the field."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import ibtree
from ibtree import InputError
from ibtree.export.validation import check_depth, check_leaves, json_float, json_int, json_list


def tiles_by_counting(leaves, shape, depth):
    """Whether leaves tile the grid: each a node meeting the grid, every cell covered once."""
    cover = np.zeros(shape, dtype=np.int64)
    for level, *index in leaves:
        size = 1 << (depth - level)
        if level < 0 or level > depth or any(i < 0 or i * size >= s for i, s in zip(index, shape)):
            return False
        cover[tuple(slice(i * size, (i + 1) * size) for i in index)] += 1
    return bool((cover == 1).all())


@pytest.mark.parametrize("shape", [(8, 8), (5, 7), (11,), (3, 4, 5)])
def test_leaves_are_accepted_exactly_when_they_tile_the_grid(shape):
    rng = np.random.default_rng(sum(shape))
    tree = ibtree.q_tree_search(ibtree.Problem.from_occupancy(rng.random(shape) ** 3), 30.0)
    depth = tree.depth
    np.testing.assert_array_equal(check_leaves(tree.leaves, shape, depth), sorted(tree.interior.tolist()))
    leaves = tree.leaves.tolist()
    candidates = [
        leaves[1:],  # a leaf missing
        leaves + [leaves[0]],  # a leaf twice
        leaves + [[depth, *([0] * len(shape))]],  # a cell inside a leaf, or a repeat
        leaves[:-1] + [[leaves[-1][0], *[i + 50 for i in leaves[-1][1:]]]],  # off the grid
        [[0, *([0] * len(shape))]],  # the root alone: a tiling
    ]
    children = [[1, *offset] for offset in itertools.product((0, 1), repeat=len(shape))]
    candidates.append(children)  # the root's children, some of which may miss the grid
    for candidate in candidates:
        expected = tiles_by_counting(candidate, shape, depth)
        if expected:
            check_leaves(np.array(candidate), shape, depth)
        else:
            with pytest.raises(InputError, match="^leaves"):
                check_leaves(np.array(candidate), shape, depth)


def test_numbers_of_the_right_kind_and_range():
    assert json_int(3.0, "depth") == 3 and json_float(None, "beta", none=math.inf) == math.inf
    assert json_list([1, 2], "x", length=2) == [1, 2]
    cases = [
        (lambda: json_int(True, "depth"), "depth: expected an integer, got True"),
        (lambda: json_int(7, "depth", low=0, high=5), "depth: expected an integer from 0 to 5, got 7"),
        (lambda: json_int(1e400, "depth"), "depth: expected an integer"),
        (lambda: json_float("1", "p_t"), "p_t: expected a number"),
        (lambda: json_float(float("nan"), "p_t"), "p_t: expected a finite number"),
        (lambda: json_float(10**400, "p_t"), "p_t: expected a finite number"),
        (lambda: json_float(1.5, "p_t", low=0.0, high=1.0), r"p_t: expected a number in \[0.0, 1.0\], got 1.5"),
        (lambda: json_list({}, "leaves"), "leaves: expected a list"),
        (lambda: json_list([1, 2, 3], "shape", most=2), "shape: expected at most 2 entries, got 3"),
        (lambda: check_depth(3, "depth", (4, 4)), r"depth: 3 does not fit the grid \(4, 4\), whose tree has depth 2"),
    ]
    for call, message in cases:
        with pytest.raises(InputError, match=message) as caught:
            call()
        assert "\n" not in str(caught.value)
