"""The counting level pass against the float pass, and the discrete-map API.

The reference is the float pass of :mod:`ibtree.core.levels` on the same map given as float
probabilities (``Problem.from_occupancy(values / L)`` or one-hot ``from_conditional``): a
different computation (``p log p`` of float masses, level by level) of the same quantities.
Both must give the same zeros (the same trees) and values within rounding of the float
pass's own terms. A direct check from the definitions, in 40-digit decimal arithmetic,
shows which of the two is the closer."""

from __future__ import annotations

import decimal
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ibtree
from datafiles import MOVINGAI_MAPS, ROS_MAPS
from handmade import assert_same_levels, discrete_problem, float_problem
from ibtree.core.count_kernels import KERNELS
from ibtree.core.counting import LevelCounts
from ibtree.core.levels import compute_levels
from ibtree.core.problem import Problem
from ibtree.io import read_map


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels():
    """The counting kernels' compiled set built (as in any process that solves large maps), so
    that the counting pass is the default; each specialisation compiles on first use. The
    plain Python ones are checked in a process without Numba in test_count_kernels.py."""
    KERNELS.compiled()


BETAS = (0.5, 10.0, 1e4, math.inf)


def assert_same_trees(counted, floated) -> None:
    for beta in BETAS:
        for search in (ibtree.q_tree_search, ibtree.greedy_search):
            mine, theirs = search(counted, beta), search(floated, beta)
            np.testing.assert_array_equal(mine.leaves, theirs.leaves)
            np.testing.assert_allclose(mine.p_t, theirs.p_t, rtol=1e-13, atol=1e-300)
            assert mine.I_TY == pytest.approx(theirs.I_TY, rel=1e-12, abs=1e-15)
            assert mine.I_TX == pytest.approx(theirs.I_TX, rel=1e-12, abs=1e-15)


@st.composite
def discrete_maps(draw):
    """A discrete map in 1-3 D (cropped sides), binary / 255 levels / K labels, with or
    without a support (the prior uniform over some cells, zero elsewhere)."""
    ndim = draw(st.sampled_from([1, 2, 3]))
    side = {1: 70, 2: 24, 3: 9}[ndim]
    shape = tuple(draw(st.integers(1, side)) for _ in range(ndim))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["binary", "levels", "labels"]))
    n = {"binary": 1, "levels": 255, "labels": draw(st.integers(2, 6))}[kind]
    top = 2 if kind == "binary" else n + (kind == "levels")
    block = 1 << int(rng.integers(0, 3))
    coarse = rng.integers(0, top, size=tuple(-(-s // block) for s in shape))
    for axis in range(ndim):
        coarse = np.repeat(coarse, block, axis=axis)
    values = coarse[tuple(slice(0, s) for s in shape)].astype(np.uint8)
    prior = None
    if draw(st.booleans()):
        support = rng.random(shape) < 0.75
        if support.any():
            prior = support.astype(np.float64) * 3.0  # uniform over the support, not normalised
    return values, kind, n, prior


# The plain kernels are patched in once for every example (the health check's worry, a
# fixture not reset between examples, does not apply).
@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(discrete_maps())
def test_counting_pass_equals_float_pass(plain_count_kernels, case):
    values, kind, n, prior = case
    counted = compute_levels(discrete_problem(values, kind, n, prior), counting=True)
    floated = compute_levels(float_problem(values, kind, n, prior), counting=False)
    assert_same_levels(counted, floated)
    assert_same_trees(counted, floated)


def test_counting_matches_exact_decimals(plain_count_kernels):
    """``a(t)`` of a 255-level map from the definitions in 40-digit decimals: the counting
    pass is within 1e-11 relative of it at every node with some gain."""
    decimal.getcontext().prec = 40
    D = decimal.Decimal
    rng = np.random.default_rng(5)
    values = rng.integers(0, 256, size=(13, 11)).astype(np.uint8)
    counted = compute_levels(Problem.from_occupancy(values, levels=255), counting=True)
    floated = compute_levels(Problem.from_occupancy(values / 255.0), counting=False)

    def phi(x: int) -> D:
        return D(x) * D(x).ln() if x > 0 else D(0)

    def e(block: np.ndarray) -> D:  # N * 255 * E(t), E = sum_y phi(p(t,y)) - phi(p(t))
        s, total = int(block.sum()), 255 * block.size
        return phi(s) + phi(total - s) - phi(total)

    unit = D(255 * values.size) * D(2).ln()
    depth = counted.depth
    worst_counted = worst_float = 0.0
    for level in range(depth):
        size = 1 << (depth - level)
        half = size // 2
        for i, j in np.ndindex(counted.a[level].shape):
            block = values[i * size : (i + 1) * size, j * size : (j + 1) * size].astype(np.int64)
            children = [block[x : x + half, y : y + half] for x in (0, half) for y in (0, half)]
            exact = float((sum(e(c) for c in children if c.size) - e(block)) / unit)
            if exact > 0:
                worst_counted = max(worst_counted, abs(counted.a[level][i, j] - exact) / exact)
                worst_float = max(worst_float, abs(floated.a[level][i, j] - exact) / exact)
    # Both are within rounding of their terms: a(t) is a difference of sums some 1e4 times
    # larger than itself at the nodes with the least gain.
    assert worst_counted < 1e-11
    assert worst_float < 1e-11


def test_dispatch_follows_the_map(plain_count_kernels):
    occupancy = np.zeros((64, 64), dtype=bool)
    occupancy[10:30, 5:40] = True
    assert compute_levels(Problem.from_occupancy(occupancy)).counts is not None
    # A uniform prior over some cells still counts; any other prior takes the float pass.
    support = np.ones((64, 64))
    support[:8] = 0.0
    assert compute_levels(Problem.from_occupancy(occupancy, prior=support)).counts is not None
    support[8, 8] = 2.0
    assert compute_levels(Problem.from_occupancy(occupancy, prior=support)).counts is None
    # Float input is not discrete, even with values 0 and 1.
    assert compute_levels(Problem.from_occupancy(occupancy.astype(float))).counts is None
    with pytest.raises(ValueError, match="discrete"):
        compute_levels(Problem.from_occupancy(occupancy.astype(float)), counting=True)


@pytest.mark.parametrize("n_classes", [8, 12])
def test_label_maps_of_more_classes_than_a_word_holds(plain_count_kernels, n_classes):
    """Up to 8 classes the two lowest levels of a 2-D label map are counted in one pass
    (class counts as the bytes of one integer); 12 classes take the pass class by class:
    both equal the float pass, and their counts numpy's block sums (the 2 x 2 counts of
    the one-pass map built on first read)."""
    rng = np.random.default_rng(n_classes)
    labels = rng.integers(0, n_classes, size=(13, 10)).astype(np.uint8)
    labels[4:12, :8] = 3  # a homogeneous part beside the noise
    counted = compute_levels(discrete_problem(labels, "labels", n_classes), counting=True)
    assert_same_levels(counted, compute_levels(float_problem(labels, "labels", n_classes), counting=False))
    padded = np.full((16, 16), -1)
    padded[:13, :10] = labels
    for level in range(counted.depth):
        block = 1 << (counted.depth - level)
        rows, cols = counted.counts.level_shape(level)
        for y in range(n_classes):
            expected = (padded == y).reshape(16 // block, block, 16 // block, block).sum(axis=(1, 3))
            np.testing.assert_array_equal(counted.counts.counts[level][y], expected[:rows, :cols])


def test_level_counts_are_narrow(plain_count_kernels):
    """One narrow integer per node: uint8 for the 2 x 2 blocks of a binary map, uint16 for
    256 levels; nothing per cell but the map."""
    binary = LevelCounts(np.zeros((64, 64), dtype=bool), levels=1)
    assert binary.counts[-1].dtype == np.uint8 and binary.counts[-1].shape == (1, 32, 32)
    grey = LevelCounts(np.zeros((64, 64), dtype=np.uint8), levels=255)
    assert grey.counts[-1].dtype == np.uint16


SHARED_MAPS = [f"ros/{stem}.yaml" for stem in ROS_MAPS] + [f"movingai/{stem}.map" for stem in MOVINGAI_MAPS]


@pytest.mark.parametrize("name", SHARED_MAPS)
def test_counting_on_every_shared_map(name, data_file):
    """Every shared MovingAI and ROS map, read as it comes (bool, plus the known mask of ROS
    maps whose unknown space weighs nothing): the counting pass gives the float pass's levels
    and trees on the same map given as float probabilities."""
    map_data = read_map(data_file(name))
    problem = Problem.from_map(map_data)
    assert problem.discrete is not None and problem.discrete.uniform
    floated = compute_levels(
        Problem.from_occupancy(map_data.occupancy.astype(np.float64), prior=map_data.p_x, known=map_data.known),
        counting=False,
    )
    counted = compute_levels(problem)
    assert_same_levels(counted, floated)
    for beta in (10.0, 1e4):
        mine, theirs = ibtree.q_tree_search(counted, beta), ibtree.q_tree_search(floated, beta)
        np.testing.assert_array_equal(mine.leaves, theirs.leaves)
        assert mine.I_TY == pytest.approx(theirs.I_TY, rel=1e-12)
        np.testing.assert_array_equal(mine.known, theirs.known)


@pytest.mark.parametrize("shape", [(7, 9), (8, 8)])
def test_lookup_at_any_order_of_nodes(plain_count_kernels, shape):
    """A table ``[n, S]`` looked up at the nodes of the level above the cells given in any
    order (rows left and re-entered): the entries at each node's cell count and sum from
    numpy's padded block sums."""
    rng = np.random.default_rng(sum(shape))
    grid = rng.random(shape) < 0.5
    counts = LevelCounts(grid, levels=1)
    table = rng.random((5, 5))
    padded = np.zeros((shape[0] + 1, shape[1] + 1), dtype=np.int64)
    padded[: shape[0], : shape[1]] = grid
    inside = np.zeros_like(padded)
    inside[: shape[0], : shape[1]] = 1
    rows, cols = -(-shape[0] // 2), -(-shape[1] // 2)

    def blocks(values):
        return values[: 2 * rows, : 2 * cols].reshape(rows, 2, cols, 2).sum(axis=(1, 3)).reshape(-1)

    flat = rng.permutation(rows * cols)
    expected = table[blocks(inside)[flat], blocks(padded)[flat]]
    np.testing.assert_array_equal(counts.lookup_at(table, flat), expected)
    np.testing.assert_array_equal(
        counts.lookup_at(table > 0.5, np.sort(flat)), table[blocks(inside), blocks(padded)] > 0.5
    )
