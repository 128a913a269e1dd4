"""Gaussian priors on chunked maps: the whole grid's prior, normalised exactly, chunk by chunk.

Compared with :func:`ibtree.gaussian_prior` on the whole grid and the in-memory solve and
path under it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ibtree
from ibtree.io.rasters import ArraySource
from ibtree.scale.path import path_chunked
from ibtree.scale.priors import GaussianPriorSource
from ibtree.scale.solve import solve_chunked


def random_map(shape, seed):
    rng = np.random.default_rng(seed)
    occupancy = rng.random(shape) ** 4
    occupancy[rng.random(shape) < 0.05] = 1.0
    return occupancy


@pytest.mark.parametrize("truncate", [None, 2.5])
@pytest.mark.parametrize("side", [8, 32])
def test_gaussian_chunked_solve_and_path_equal_the_in_memory_ones(truncate, side):
    shape = (40, 52)
    occupancy = random_map(shape, 3)
    known = np.random.default_rng(1).random(shape) > 0.1
    mean, variance = [18.0, 30.0], 60.0
    prior = ibtree.gaussian_prior(shape, mean, variance, truncate=truncate)
    problem = ibtree.Problem.from_occupancy(occupancy, prior=prior * known, known=known)
    source = GaussianPriorSource(ArraySource(occupancy, known=known), mean, variance, truncate=truncate, slab_cells=100)
    # The weights themselves: the whole grid's prior, box by box.
    weights = source.read((3, 5), (20, 41))[1]
    np.testing.assert_allclose(weights, np.where(known, prior, 0.0)[3:20, 5:41], rtol=1e-13, atol=0)
    for beta in (50.0, 3000.0):
        direct = ibtree.q_tree_search(problem, beta)
        chunked = solve_chunked(source, beta, chunk_side=side)
        np.testing.assert_array_equal(chunked.leaves, direct.leaves)
        for name in ("I_TY", "I_TX", "I_XY", "H_X"):
            assert math.isclose(getattr(chunked, name), getattr(direct, name), rel_tol=1e-11), name
    table = ibtree.beta_path(problem).breakpoints
    mine = path_chunked(source, chunk_side=side).breakpoints
    np.testing.assert_allclose(mine.beta, table.beta, rtol=1e-9)
    np.testing.assert_array_equal(mine.n_leaves, table.n_leaves)
    np.testing.assert_allclose(mine.I_TY, table.I_TY, rtol=1e-9)


def test_a_far_gaussian_is_normalised_in_log_space_as_on_the_whole_grid():
    """A mean 30 standard deviations off the grid: every density underflows before
    normalising, none after."""
    shape = (24, 24)
    occupancy = random_map(shape, 8)
    mean, variance = [-60.0, 12.0], 2.0
    prior = ibtree.gaussian_prior(shape, mean, variance)
    assert prior[0].sum() > 0.9 and np.exp(-0.5 * 60**2 / 2) == 0.0
    source = GaussianPriorSource(ArraySource(occupancy), mean, variance, slab_cells=48)
    np.testing.assert_allclose(source.read((0, 0), shape)[1], prior, rtol=1e-12, atol=1e-300)
    direct = ibtree.q_tree_search(ibtree.Problem.from_occupancy(occupancy, prior=prior), 1e4)
    chunked = solve_chunked(source, 1e4, chunk_side=8)
    np.testing.assert_array_equal(chunked.leaves, direct.leaves)


def test_bad_gaussian_priors_are_refused_in_one_line():
    occupancy = np.zeros((8, 8))
    with pytest.raises(ibtree.InputError, match="own prior array"):
        GaussianPriorSource(ArraySource(occupancy, prior=np.ones((8, 8))), [1.0, 1.0], 1.0)
    with pytest.raises(ibtree.InputError, match="no cell lies within"):
        GaussianPriorSource(ArraySource(occupancy), [100.0, 100.0], 1.0, truncate=2.0)
    with pytest.raises(ibtree.InputError, match="expected 2 values"):
        GaussianPriorSource(ArraySource(occupancy), [1.0], 1.0)
