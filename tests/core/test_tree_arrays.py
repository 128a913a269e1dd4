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

from ibtree.core.tree_arrays import as_3d, phi_sums, sum_children

shapes = st.lists(st.integers(1, 9), min_size=1, max_size=3).map(tuple)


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


@given(shapes, st.integers(0, 2))
def test_sum_children_keeps_leading_axes(shape, lead):
    rng = np.random.default_rng(sum(shape))
    array = rng.integers(0, 100, size=(2,) * lead + shape).astype(np.float64)
    got = sum_children(array, len(shape))
    expected = np.zeros((2,) * lead + tuple(-(-s // 2) for s in shape))
    for cell in itertools.product(*map(range, shape)):
        expected[(Ellipsis,) + parent_of(cell)] += array[(Ellipsis,) + cell]
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("shape", [(4,), (4, 5), (4, 5, 6)])
def test_as_3d_is_a_view_with_trailing_unit_axes(shape):
    array = np.arange(math.prod(shape)).reshape(shape)
    view = as_3d(array)
    assert view.shape == shape + (1,) * (3 - len(shape)) and np.shares_memory(view, array)
    np.testing.assert_array_equal(view.reshape(shape), array)


def test_phi_equals_scipy_xlogy_to_a_few_ulp_and_is_exact_at_zero(recwarn):
    from scipy.special import xlogy

    from ibtree.core.levels import phi

    values = np.concatenate([[0.0, 1.0, 5e-324, 1e-300], np.random.default_rng(0).random(10_000) ** 8])
    expected = xlogy(values, values)
    got = phi(values)
    assert got[0] == 0.0 and got[1] == 0.0
    np.testing.assert_allclose(got, expected, rtol=8 * np.finfo(float).eps, atol=0)
    assert len(recwarn) == 0


@pytest.mark.parametrize("shape", [(1,), (7,), (5, 6, 7), (3, 2049), (8, 8)])
def test_level_shape_and_sum_children_by_hand(shape):
    from ibtree.core.levels import level_shape, sum_children, upsample

    depth = max(int(s) - 1 for s in shape).bit_length()
    values = np.random.default_rng(1).random(shape)
    for level in range(depth, -1, -1):
        size = 2 ** (depth - level)
        assert level_shape(shape, depth, level) == tuple(math.ceil(s / size) for s in shape)
    # sum_children against an explicit sum over each node's block of the grid.
    summed = sum_children(values, len(shape))
    expected = np.zeros(level_shape(shape, depth, depth - 1) if depth else shape)
    if depth:
        for index in np.ndindex(*values.shape):
            expected[tuple(i // 2 for i in index)] += values[index]
        np.testing.assert_allclose(summed, expected, rtol=1e-15)
        parent = upsample(summed, shape)
        assert parent.shape == shape
        for index in np.ndindex(*shape):
            assert parent[index] == summed[tuple(i // 2 for i in index)]
