"""Cropped levels against the same map embedded by hand in a zero-prior cube.

Today's trees cover the cube of side 2**depth around the grid, but only the nodes meeting the
grid exist. The reference here is what the code did before: the map written explicitly into a
``(2**depth,) * d`` array with prior 0 outside, solved by the same searches. Padding carries no
mass, so both must give the same leaves (once the padded solve's leaves outside the grid are
dropped), the same measures and the same critical betas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ibtree
from ibtree.core.problem import Problem
from strategies import betas, problems


def embedded(problem: Problem) -> Problem:
    """The same p(y|x), p(x) written into the cube of side 2**depth, zero weight outside.

    Built with the dataclass constructor so that the cells' numbers are bit for bit the
    problem's own (a constructor would renormalise the prior over a differently shaped sum).
    Outside the grid p(y|x) is uniform (any distribution: its weight is 0).
    """
    side = 1 << problem.depth
    cube = (side,) * problem.ndim
    inside = tuple(slice(0, s) for s in problem.shape)
    conditional = np.full((problem.n_classes,) + cube, 1.0 / problem.n_classes)
    conditional[(slice(None),) + inside] = problem.conditional
    weight = np.zeros(cube)
    weight[inside] = problem.weight
    return Problem(
        shape=cube, depth=problem.depth, conditional=conditional, weight=weight, known=np.ones(cube, dtype=bool)
    )


def inside_rows(tree, shape) -> np.ndarray:
    """Rows of ``tree.leaves`` whose node has a cell of the grid ``shape``."""
    size = 1 << (tree.depth - tree.leaves[:, 0])
    return ((tree.leaves[:, 1:] * size[:, None]) < np.asarray(shape)).all(axis=1)


def assert_same_tree(cropped, padded, shape):
    keep = inside_rows(padded, shape)
    np.testing.assert_array_equal(cropped.leaves, padded.leaves[keep])
    np.testing.assert_allclose(cropped.p_t, padded.p_t[keep], rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(cropped.p_y_given_t, padded.p_y_given_t[keep], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(
        cropped.encoder,
        np.unique(padded.encoder[tuple(slice(0, s) for s in shape)], return_inverse=True)[1].reshape(shape),
    )
    for name in ("I_TY", "I_TX", "I_XY", "H_X", "lagrangian"):
        assert getattr(cropped, name) == pytest.approx(getattr(padded, name), rel=1e-12, abs=1e-13), name
    # Interior nodes of the padded tree all meet the grid: zero-mass nodes are never expanded.
    np.testing.assert_array_equal(cropped.interior, padded.interior)


@given(problem=problems(), beta=betas)
def test_searches_equal_the_zero_prior_cube(problem, beta):
    cube = embedded(problem)
    for search in (ibtree.q_tree_search, ibtree.greedy_search):
        assert_same_tree(search(problem, beta), search(cube, beta), problem.shape)


@given(problem=problems(), algorithm=st.sampled_from(["qtree", "greedy"]))
def test_beta_path_equals_the_zero_prior_cube(problem, algorithm):
    path = ibtree.beta_path(problem, algorithm=algorithm)
    reference = ibtree.beta_path(embedded(problem), algorithm=algorithm)
    for level, values in enumerate(path.beta_star):
        crop = reference.beta_star[level][tuple(slice(0, s) for s in values.shape)]
        np.testing.assert_allclose(values, crop, rtol=1e-12)
        # The cube's nodes that hold no cell are never expanded.
        outside = np.ones(reference.beta_star[level].shape, dtype=bool)
        outside[tuple(slice(0, s) for s in values.shape)] = False
        assert np.isinf(reference.beta_star[level][outside]).all()
    np.testing.assert_allclose(path.breakpoints.beta, reference.breakpoints.beta, rtol=1e-12)
    np.testing.assert_allclose(path.breakpoints.I_TX, reference.breakpoints.I_TX, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(path.breakpoints.I_TY, reference.breakpoints.I_TY, rtol=1e-12, atol=1e-13)
    # The cropped path counts the leaves that meet the grid; count them in the cube's trees.
    for j in range(len(path.breakpoints)):
        above = path.breakpoints.beta[j + 1] if j + 1 < len(path.breakpoints) else math.inf
        tree = reference.at(above if math.isfinite(above) else math.inf)
        assert path.breakpoints.n_leaves[j] == inside_rows(tree, problem.shape).sum()


@pytest.mark.parametrize("shape", [(3, 37), (37, 3), (5, 6, 7), (2, 9, 3), (13,), (1, 17)])
def test_thin_and_odd_maps_equal_the_zero_prior_cube(shape):
    rng = np.random.default_rng(len(shape) * 100 + shape[0])
    occupancy = np.kron(rng.random(tuple(-(-s // 2) for s in shape)) < 0.4, np.ones((2,) * len(shape)))
    occupancy = np.clip(occupancy[tuple(slice(0, s) for s in shape)] + 0.1 * rng.random(shape), 0, 1)
    problem = Problem.from_occupancy(occupancy, prior=rng.random(shape) + 0.2)
    cube = embedded(problem)
    path, reference = ibtree.beta_path(problem), ibtree.beta_path(cube)
    assert len(path.breakpoints) > 2
    for beta in [*path.breakpoints.beta[1:] * (1 + 1e-9), 3.0, 50.0, math.inf]:
        assert_same_tree(ibtree.q_tree_search(problem, beta), ibtree.q_tree_search(cube, beta), shape)
        assert_same_tree(path.at(beta), reference.at(beta), shape)
        assert_same_tree(ibtree.greedy_search(problem, beta), ibtree.greedy_search(cube, beta), shape)
