"""Arrays over the nodes of T_W (``ibtree/core/tree_arrays.py``): phi against scipy's xlogy,
level shapes, sums over children and upsampling against plain loops over the cells."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.special import xlogy

from ibtree.core.tree_arrays import as_3d, level_shape, phi, phi_sums, sum_children, upsample

shapes = st.lists(st.integers(1, 9), min_size=1, max_size=3).map(tuple)


def test_phi_is_xlogy_with_exact_zeros_and_no_warnings():
    values = np.concatenate([[0.0, 5e-324, 1e-300, 0.5, 1.0, 2.0], np.random.default_rng(0).random(1000)])
    got = phi(values)
    np.testing.assert_allclose(got, xlogy(values, values), rtol=1e-14, atol=0)
    assert got[0] == 0.0  # 0 log 0 = 0 (a signed zero is still zero)
    assert got is not values


def test_phi_sums_are_the_class_sum_and_the_total():
    mass = np.random.default_rng(1).random((3, 4, 5))
    f, g = phi_sums(mass)
    np.testing.assert_allclose(f, xlogy(mass, mass).sum(axis=0), rtol=1e-13)
    np.testing.assert_allclose(g, xlogy(mass.sum(axis=0), mass.sum(axis=0)), rtol=1e-13)
    # A broadcast total (a uniform prior) gives one value everywhere.
    f, g = phi_sums(mass, np.broadcast_to(0.25, (4, 5)))
    np.testing.assert_allclose(g, np.full((4, 5), 0.25 * math.log(0.25)), rtol=1e-15)


def parent_of(index):
    return tuple(i // 2 for i in index)


@given(shapes)
def test_level_shape_counts_the_nodes_that_meet_the_grid(shape):
    depth = max(0, math.ceil(math.log2(max(shape))))
    for level in range(depth + 1):
        size = 2 ** (depth - level)
        # The nodes of a level that hold at least one cell, found cell by cell.
        nodes = {tuple(i // size for i in cell) for cell in itertools.product(*map(range, shape))}
        expected = tuple(max(n[a] for n in nodes) + 1 for a in range(len(shape)))
        assert level_shape(shape, depth, level) == expected
        assert len(nodes) == math.prod(expected)


@given(shapes, st.integers(0, 2))
def test_sum_children_adds_each_cell_into_its_parent(shape, lead):
    rng = np.random.default_rng(sum(shape))
    array = rng.integers(0, 100, size=(2,) * lead + shape).astype(np.float64)
    got = sum_children(array, len(shape))
    expected = np.zeros((2,) * lead + tuple(-(-s // 2) for s in shape))
    for cell in itertools.product(*map(range, shape)):
        expected[(Ellipsis,) + parent_of(cell)] += array[(Ellipsis,) + cell]
    np.testing.assert_array_equal(got, expected)


@given(shapes)
def test_upsample_gives_every_child_its_parent(shape):
    parent_shape = tuple(-(-s // 2) for s in shape)
    parents = np.arange(math.prod(parent_shape)).reshape(parent_shape)
    got = upsample(parents, shape)
    assert got.shape == shape and got.flags.c_contiguous
    for cell in itertools.product(*map(range, shape)):
        assert got[cell] == parents[parent_of(cell)]


@pytest.mark.parametrize("shape", [(4,), (4, 5), (4, 5, 6)])
def test_as_3d_is_a_view_with_trailing_unit_axes(shape):
    array = np.arange(math.prod(shape)).reshape(shape)
    view = as_3d(array)
    assert view.shape == shape + (1,) * (3 - len(shape)) and np.shares_memory(view, array)
    np.testing.assert_array_equal(view.reshape(shape), array)
