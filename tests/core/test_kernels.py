"""The loop kernels of the level pass (``ibtree/core/kernels.py``): the fused K = 2 pass, compiled,
in parallel on every level and as plain Python, equals the numpy pass and scipy's xlogy, exact
zeros included."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given

import ibtree
from ibtree.core.levels import compute_levels
from oracle import block_sums, mutual_information_xy, padded_joint
from strategies import problems
from withoutnumba import run_without_numba


# -- the fused K = 2 pass --------------------------------------------------------------------------
def _xlogy_node_quantities(problem, level):
    """a(t), b(t) of every node of ``level`` in bits from block sums of the hand-padded joint
    and scipy's xlogy: a = sum_c E(c) - E(t), b = G(t) - sum_c G(c), E = sum_y xlogy - G."""
    from scipy.special import xlogy

    joint = padded_joint(problem)
    parents = block_sums(joint, problem.depth, level)
    children = block_sums(joint, problem.depth, level + 1)
    ndim = problem.ndim
    kids = np.stack([children[tuple(slice(o, None, 2) for o in off)] for off in itertools.product((0, 1), repeat=ndim)])
    g_kids = xlogy(kids.sum(axis=-1), kids.sum(axis=-1)).sum(axis=0)
    f_kids = xlogy(kids, kids).sum(axis=(0, -1))
    g = xlogy(parents.sum(axis=-1), parents.sum(axis=-1))
    f = xlogy(parents, parents).sum(axis=-1)
    a = ((f_kids - g_kids) - (f - g)) / math.log(2)
    b = (g - g_kids) / math.log(2)
    crop = tuple(slice(0, math.ceil(s / 2 ** (problem.depth - level))) for s in problem.shape)
    return a[crop], b[crop]


@given(problem=problems(classes=(2,)))
def test_fused_pass_equals_the_numpy_pass_and_scipy_xlogy(problem):
    pytest.importorskip("numba")
    fused = compute_levels(problem, fused=True)
    plain = compute_levels(problem, fused=False)
    for level in range(problem.depth):
        np.testing.assert_allclose(fused.mass[level], plain.mass[level], rtol=1e-12, atol=0)
        np.testing.assert_allclose(fused.a[level], plain.a[level], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(fused.b[level], plain.b[level], rtol=1e-12, atol=1e-15)
        a, b = _xlogy_node_quantities(problem, level)
        np.testing.assert_allclose(fused.a[level], a, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(fused.b[level], b, rtol=1e-9, atol=1e-12)
    assert fused.mutual_information == pytest.approx(mutual_information_xy(padded_joint(problem)), abs=1e-11)


def assert_levels_agree(fused, plain):
    """The fused and the numpy pass: the same exact zeros of a, and a, b, p(t, y) to rounding."""
    for level in range(plain.depth):
        # Homogeneous blocks give exactly 0 in both, not a rounding residue.
        assert ((fused.a[level] == 0) == (plain.a[level] == 0)).all()
        np.testing.assert_allclose(fused.a[level], plain.a[level], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(fused.b[level], plain.b[level], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(fused.mass[level], plain.mass[level], rtol=1e-12, atol=0)


def test_fused_pass_on_a_large_binary_map_keeps_exact_zeros_and_the_trees():
    pytest.importorskip("numba")
    rng = np.random.default_rng(3)
    occupancy = np.kron(rng.random((40, 60)) < 0.3, np.ones((8, 8))).astype(float)[:300, :450]
    occupancy[100:140, 200:260] = rng.random((40, 60))
    for prior in (None, rng.random(occupancy.shape) + 0.5):
        problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
        fused, plain = compute_levels(problem, fused=True), compute_levels(problem, fused=False)
        assert_levels_agree(fused, plain)
        for beta in (5.0, 300.0, math.inf):
            mine, theirs = ibtree.q_tree_search(fused, beta), ibtree.q_tree_search(plain, beta)
            np.testing.assert_array_equal(mine.leaves, theirs.leaves)
            assert mine.I_TY == pytest.approx(theirs.I_TY, rel=1e-12)
    # Large enough for the parallel kernel over the cells (a level of at least 2**18 nodes).
    occupancy = np.kron(rng.random((129, 128)) < 0.5, np.ones((8, 8)))[:1030] * 0.8 + 0.1 * (
        rng.random((1030, 1024)) < 0.05
    )
    prior = np.where(rng.random(occupancy.shape) < 0.2, 0.0, 1.0)
    parallel = ibtree.core.kernels.KERNELS.compiled().fused_cells_parallel
    before = set(parallel.signatures)
    for problem in (ibtree.Problem.from_occupancy(occupancy), ibtree.Problem.from_occupancy(occupancy, prior=prior)):
        fused, plain = compute_levels(problem, fused=True), compute_levels(problem, fused=False)
        assert fused.a[-1].size >= ibtree.core.levels.PARALLEL_FROM
        assert_levels_agree(fused, plain)
    # A uniform prior (its broadcast weight not read) and one given cell by cell: one
    # specialisation of the kernel, not one for a strided weight and one for a contiguous.
    assert len(set(parallel.signatures) - before) <= 1


@pytest.mark.parametrize("shape", [(37, 45), (300,), (9, 17, 5), (2, 2), (3, 1)])
def test_fused_pass_in_parallel_on_every_level_equals_the_numpy_pass(shape, monkeypatch):
    # Every kernel call split over the threads, whatever its size: the parallel kernels of
    # every level (large maps reach them only for levels of 2**18 nodes) and small depths.
    pytest.importorskip("numba")
    monkeypatch.setattr(ibtree.core.levels, "PARALLEL_FROM", 0)
    rng = np.random.default_rng(len(shape))
    occupancy = np.where(rng.random(shape) < 0.3, 1.0, rng.random(shape))
    occupancy[rng.random(shape) < 0.2] = 0.0
    for prior in (None, np.where(rng.random(shape) < 0.3, 0.0, rng.random(shape))):
        if prior is not None and not prior.any():
            prior[(0,) * len(shape)] = 1.0
        problem = ibtree.Problem.from_occupancy(occupancy, prior=prior)
        fused, plain = compute_levels(problem, fused=True), compute_levels(problem, fused=False)
        assert_levels_agree(fused, plain)
        for level in range(problem.depth):
            a, b = _xlogy_node_quantities(problem, level)
            np.testing.assert_allclose(fused.a[level], a, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(fused.b[level], b, rtol=1e-9, atol=1e-12)


def test_fused_pass_needs_two_classes():
    problem = ibtree.Problem.from_conditional(np.full((4, 4, 3), 1 / 3))
    with pytest.raises(ValueError, match="K = 2"):
        compute_levels(problem, fused=True)


def test_without_numba_the_numpy_pass_runs_and_agrees():
    import json

    occupancy = np.random.default_rng(8).random((37, 21)).round(2)
    a_text, message = run_without_numba(
        "import ibtree.core.levels as levels\n"
        "levels.FUSED_FROM = levels.FUSED_LOADS_NUMBA_FROM = 0  # fused for any map with Numba\n"
        f"problem = ibtree.Problem.from_occupancy(np.array({occupancy.tolist()}))\n"
        "result = levels.compute_levels(problem)\n"
        "print(json.dumps([level.tolist() for level in result.a]))\n"
        "try:\n"
        "    levels.compute_levels(problem, fused=True)\n"
        "except ValueError as error:\n"
        "    print(error)\n"
    )
    assert "Numba" in message
    problem = ibtree.Problem.from_occupancy(occupancy)
    reference = compute_levels(problem, fused=False)
    for mine, theirs in zip(json.loads(a_text), reference.a):
        np.testing.assert_allclose(np.array(mine), theirs, rtol=1e-12, atol=1e-15)
