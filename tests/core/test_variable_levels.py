"""The several-variable pass's unstored level above the cells (``ibtree/core/variable_levels.py``):
the nodes a tree reads are computed alone, bit for bit what the whole level holds; a search
builds no whole level; the level's sums of each ``a_V`` are the whole level's sums.

The values themselves are checked against the numpy pass (and that against scipy) in
``test_variable_kernels.py``; here the lazy reads are checked against the whole level built
by the same pass."""

from __future__ import annotations

import numpy as np
import pytest

import ibtree
from handmade import blocky
from ibtree.core.variable_kernels import KERNELS

SHAPES = {"2-D 37x23": (37, 23), "3-D 9x8x5": (9, 8, 5), "1-D 300": (300,), "2-D 4x3": (4, 3)}


def several(shape, seed=11, prior=False):
    """Occupancy and people (K = 2, with exact 0/1 cells) and terrain (K = 3) on ``shape``."""
    rng = np.random.default_rng(seed)
    occupancy = rng.random(shape)
    occupancy[rng.random(shape) < 0.3] = 1.0
    people = rng.random(shape)
    as_classes = lambda p: np.stack([1 - p, p], axis=-1)  # noqa: E731
    return ibtree.Problem.from_variables(
        {"occupancy": as_classes(occupancy), "terrain": blocky(rng, shape, 3, 2)},
        {"people": as_classes(people)},
        {"terrain": 0.5, "people": 0.7},
        prior=rng.random(shape) if prior else None,
    )


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_nodes_read_alone_equal_the_whole_level_bit_for_bit(name):
    from ibtree.core.levels import compute_levels

    problem = several(SHAPES[name], prior=name.startswith("1-D"))
    lazy, whole = compute_levels(problem, fused=True), compute_levels(problem, fused=True)
    bottom = problem.depth - 1
    size = int(np.prod(lazy.a[bottom].shape))
    flat = np.unique(np.random.default_rng(0).integers(0, size, max(1, size // 3)))
    for gains, full in zip(lazy.by_variable, whole.by_variable):
        got = gains[bottom].reshape(-1)[flat]
        expected = np.asarray(full[bottom]).reshape(-1)[flat]
        np.testing.assert_array_equal(got, expected)
        assert gains[bottom].sum() == pytest.approx(float(np.asarray(full[bottom]).sum()), rel=1e-12, abs=1e-15)
    stacked = whole.mass[bottom]
    np.testing.assert_array_equal(lazy.node_masses(bottom, flat), stacked.reshape(stacked.shape[0], -1)[:, flat])
    for own, variable in zip(whole.variable_levels, problem.variables):  # each variable's rows
        np.testing.assert_array_equal(own.mass[bottom], stacked[variable.columns])
    # A prior given cell by cell (1-D) and a uniform one (2-D, its broadcast weight not read):
    # one specialisation of the kernel, not one for a strided weight and one for a contiguous.
    compiled = KERNELS.compiled()
    if compiled.with_numba:
        assert len(compiled.parent_nodes.signatures) <= 1


def test_a_search_builds_no_whole_level_and_scores_as_the_whole_level():
    from ibtree.core.levels import compute_levels

    problem = several((37, 23))
    lazy, whole = compute_levels(problem, fused=True), compute_levels(problem, fused=True)
    for level in whole.by_variable[0]:
        np.asarray(level)  # every level of `whole` built
    parents = lazy.by_variable[0][problem.depth - 1].parents
    for beta in (3.0, 30.0, 1e4):
        got, expected = ibtree.q_tree_search(lazy, beta), ibtree.q_tree_search(whole, beta)
        assert got.leaves.tolist() == expected.leaves.tolist()
        assert got.information == expected.information  # the same values, summed in the same order
        np.testing.assert_array_equal(got.p_y_given_t, expected.p_y_given_t)
    # The last tree has leaves and interior nodes at the level: both kinds of read were made.
    bottom = problem.depth - 1
    assert (got.leaves[:, 0] == bottom).any() and (got.interior[:, 0] == bottom).any()
    assert not parents.built
    assert whole.by_variable[0][problem.depth - 1].parents.built
